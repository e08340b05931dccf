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
    """One ``--flag`` per field of dataclass ``cls`` (``env_id`` -> ``--env-id``).

    The help text of a flag is ``cls.HELP[field name]`` where the class gives one.
    """
    p = argparse.ArgumentParser(description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    hints = typing.get_type_hints(cls)
    helps = getattr(cls, "HELP", {})
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        tp, optional = _base_type(hints[f.name])
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        text = helps.get(f.name, " ")
        if tp is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=text)
        elif typing.get_origin(tp) is list:
            p.add_argument(flag, nargs="*", default=default, type=typing.get_args(tp)[0], help=text)
        elif typing.get_origin(tp) is dict or tp is dict:
            p.add_argument(flag, type=json.loads, default=default, help=(text + " (a JSON object)").strip())
        else:
            p.add_argument(flag, type=tp, default=default, help=text)
    return p


def parse_options(cls, description: str, argv=None):
    args = build_parser(cls, description).parse_args(argv)
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})
