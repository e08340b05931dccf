"""Command-line flags from an options dataclass (used by train.py and evaluate.py)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import types
import typing


def _base_type(tp):
    """``int | None`` -> (int, optional); ``list[str]`` -> (list, str)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _base_type(args[0])[0], True
    return tp, False


def build_parser(cls, description: str) -> argparse.ArgumentParser:
    """One ``--flag`` per field of dataclass ``cls`` (``env_id`` -> ``--env-id``)."""
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        tp, optional = _base_type(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if tp is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        elif typing.get_origin(tp) is list:
            p.add_argument(flag, nargs="*", default=default, type=typing.get_args(tp)[0])
        elif typing.get_origin(tp) is dict or tp is dict:
            p.add_argument(flag, type=json.loads, default=default, help="a JSON object")
        else:
            p.add_argument(flag, type=tp, default=default)
    return p


def parse_options(cls, description: str, argv=None):
    args = build_parser(cls, description).parse_args(argv)
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})
