"""Command-line flags from an options dataclass (used by train.py and evaluate.py), and their error handling.

Bad input (a malformed flag, bad JSON, a bad value, a missing or corrupt file) prints one
line, ``<prog>: error: <message>``, on stderr and exits with status 2: :class:`OneLineParser`
for the flags, :func:`run_main` for what the program itself rejects.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import types
import typing
import zipfile
from collections.abc import Callable, Sequence

import gymnasium
import yaml

from .errors import MissingExtraError

if typing.TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = typing.TypeVar("T", bound="DataclassInstance")


def _base_type(tp):
    """``int | None`` -> int; anything else unchanged (``list[str]`` stays ``list[str]``)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return _base_type(next(a for a in typing.get_args(tp) if a is not type(None)))
    return tp


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage dump) and exit 2."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


def json_object(text: str) -> dict:
    """argparse type: a JSON object (dict); ArgumentTypeError with the parser's reason otherwise."""
    try:
        value = json.loads(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r} is not valid JSON ({e})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"{text!r} is not a JSON object ({{...}})")
    return value


def field_default(f: dataclasses.Field, owner: str) -> typing.Any:
    """The default of dataclass field ``f`` (its ``default``, or a fresh ``default_factory()``); TypeError
    naming ``owner`` (the class) when it has neither: every option needs a default."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise TypeError(f"{owner}.{f.name} has no default: every option needs one")


def build_parser(cls: type, description: str, prog: str | None = None) -> argparse.ArgumentParser:
    """One ``--flag`` per field of dataclass ``cls`` (``env_id`` -> ``--env-id``).

    The help text of a flag is its field's ``metadata["help"]``
    (``field(default=..., metadata={"help": "..."})``; argparse %-formats it, so ``%%`` for ``%``);
    ``metadata["choices"]``, if given, the values a scalar flag accepts.

    Raises
    ------
    TypeError
        A field without help text.
    """
    p = OneLineParser(prog=prog, description=description, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        tp = _base_type(hints[f.name])
        default = field_default(f, cls.__name__)
        if "help" not in f.metadata:
            raise TypeError(
                f"{cls.__name__}.{f.name} has no help text: declare it with field(metadata={{'help': ...}})"
            )
        text = f.metadata["help"]
        if tp is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=text)
        elif typing.get_origin(tp) is list:
            if not default:  # "(default: [])" reads as a value; say none, the field's help says what none means
                text += " (default: none)%(default).0s"
            p.add_argument(flag, nargs="*", default=default, type=typing.get_args(tp)[0], help=text)
        elif typing.get_origin(tp) is dict or tp is dict:
            p.add_argument(flag, type=json_object, default=default, help=text + " (a JSON object)")
        else:  # metadata "choices": the accepted values (argparse lists them in the help and the error)
            p.add_argument(flag, type=tp, default=default, help=text, choices=f.metadata.get("choices"))
    return p


def parse_options(cls: type[T], description: str, argv: Sequence[str] | None = None, prog: str | None = None) -> T:
    """An instance of dataclass ``cls`` from the command line ``argv`` (default ``sys.argv[1:]``); ``prog``
    names the program in usage and errors (default: argparse's, from ``sys.argv[0]``)."""
    args = build_parser(cls, description, prog).parse_args(argv)
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})


def user_errors() -> tuple[type[BaseException], ...]:
    """The exceptions :func:`run_main` reports as bad input: the library raises these for bad
    options, parameters and files (ValueError, including JSON errors and the refusals of
    :mod:`agents.files.loading` and :mod:`agents.training.trainer`; OSError for missing or unwritable paths;
    a bad zip; yaml and Gymnasium errors; a missing optional extra, :class:`agents.errors.MissingExtraError`)."""

    errors: list[type[BaseException]] = [ValueError, OSError, zipfile.BadZipFile, MissingExtraError]
    return (*errors, yaml.YAMLError, gymnasium.error.Error)


def run_main(prog: str, main: Callable[[], int]) -> int:
    """``main()``, with bad input reported as one line ``<prog>: error: ...`` on stderr and status 2.

    Other exceptions (bugs) keep their traceback.
    """
    try:
        return main()
    except user_errors() as e:
        print(f"{prog}: error: {' '.join(str(e).split()) or type(e).__name__}", file=sys.stderr)
        return 2


TORCH_THREADS_ENV = "UAVTRACK_TORCH_THREADS"
"""Environment variable with the torch thread count of the entry points (default 1)."""


def set_torch_threads(n: int | None = None) -> int:
    """Set this process's torch (intra-op) thread count; for entry points only. Returns it.

    ``train.py``, ``evaluate.py`` and ``python -m agents.card`` call it before anything else;
    library functions (:func:`load_agent`, :func:`agents.training.trainer.train`, the benchmark) never
    change the count. ``n`` defaults to ``$UAVTRACK_TORCH_THREADS``, else 1: the networks are
    small MLPs, for which one thread per process is fastest on a few shared cores. Unless
    ``OMP_NUM_THREADS`` is set, it is set to ``n`` too, so that worker processes the program
    starts (``evaluate.py --workers``) begin with the same count.
    """
    import torch  # lazy: torch is slow to import

    if n is None:
        text = os.environ.get(TORCH_THREADS_ENV, "").strip() or "1"
        try:
            n = int(text)
        except ValueError:
            raise ValueError(f"{TORCH_THREADS_ENV} = {text!r} must be a positive integer") from None
    if n < 1:
        raise ValueError(f"torch threads = {n} must be >= 1 ({TORCH_THREADS_ENV})")
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
    torch.set_num_threads(n)
    return n
