"""Bounded reading of untrusted files (agent folders, run folders, exports from others), and atomic writes.

Every file the loaders read from a folder someone else may have made goes through here:

- :func:`read_bytes`: a regular file only (no device, FIFO or socket: a symlink to ``/dev/zero`` is
  refused before a byte is read), at most ``max_bytes`` (the file is never read further), and, given
  ``folder``, resolving inside that folder (no symlink or ``..`` out of it);
- :func:`read_json`: :func:`read_bytes`, then a nesting-depth check on the text BEFORE parsing
  (``[`` x 200,000 is a ValueError naming the file, never a RecursionError);
- :func:`check_env_id`: an env id from a file must be one of the registered uavtrack ids
  (:data:`uavtrack_env.ENV_IDS`), so that ``gym.make`` never imports a module a file names
  (``"pkg.mod:UAVTrack-v0"`` makes Gymnasium import ``pkg.mod``);
- :func:`child`: a path built from file contents that must stay inside its folder.

Each error is a ValueError (an OSError for a missing file) naming the file.

What the package writes appears complete or not at all (written beside the target, then ``os.replace``):
:func:`write_json` (run.json, agent.json, a summary), :func:`write_folder` (a saved agent, an export),
:func:`replace_dir`.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
from collections.abc import Callable
from typing import Any

import uavtrack_env

MAX_JSON_BYTES = 16 * 2**20
"""Largest JSON file the loaders read (agent.json, vecnormalize.json, run.json, policy exports,
tuned_law.json: the largest the project writes is ~100 kB)."""
MAX_JSON_DEPTH = 64
"""Deepest nesting of arrays/objects accepted in such a file (the project's own files nest < 10 deep)."""
MAX_ZIP_ENTRY_BYTES = 64 * 2**20
"""Largest entry of a model zip the loaders read (the pretrained models are < 1 MB)."""

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def check_regular(path: str, folder: str | None = None, what: str = "file") -> str:
    """``path`` if it is a regular file (after links) that, given ``folder``, resolves inside it.

    FileNotFoundError if it does not exist; ValueError naming it for a device, FIFO, socket,
    folder, or a link out of ``folder``.
    """
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path} does not exist") from None
    except OSError as e:
        raise ValueError(f"{what} {path}: cannot read it ({e.strerror or e})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {path} is not a regular file (a device, FIFO, socket or folder); refused")
    if folder is not None and not inside(path, folder):
        raise ValueError(f"{what} {path} resolves to {os.path.realpath(path)}, outside {folder}; refused")
    return path


def inside(path: str, folder: str) -> bool:
    """Whether ``path`` lies in ``folder`` (after resolving links)."""
    path, folder = os.path.realpath(path), os.path.realpath(folder)
    return os.path.commonpath([path, folder]) == folder


MAX_SPACE_SIZE = 4096
"""Most entries a space (observation or action Box) read from a file may have; the uavtrack
observations have 8 or 11, the actions 2. Checked before anything of that shape is allocated."""


def check_shape(shape: object, where: str) -> tuple[int, ...]:
    """``shape`` (a list of non-negative ints, at most 4 of them, at most :data:`MAX_SPACE_SIZE`
    entries in all) as a tuple; ValueError naming ``where`` otherwise."""
    if not isinstance(shape, list | tuple) or len(shape) > 4:
        raise ValueError(f"{where}: shape {str(shape)[:100]} is not a list of at most 4 sizes")
    if not all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= MAX_SPACE_SIZE for n in shape):
        raise ValueError(f"{where}: shape {str(shape)[:100]} must hold sizes in [0, {MAX_SPACE_SIZE}]")
    size = 1
    for n in shape:
        size *= n
    if size > MAX_SPACE_SIZE:
        raise ValueError(f"{where}: shape {tuple(shape)} has {size:,} entries (at most {MAX_SPACE_SIZE}); refused")
    return tuple(shape)


def read_bytes(path: str, max_bytes: int, folder: str | None = None, what: str = "file") -> bytes:
    """The contents of the regular file ``path`` (:func:`check_regular`), refused above ``max_bytes``."""
    check_regular(path, folder, what)
    try:
        with open(path, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):  # swapped after the check
                raise ValueError(f"{what} {path} is not a regular file; refused")
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise ValueError(f"{what} {path}: cannot read it ({e.strerror or e})") from None
    if len(data) > max_bytes:
        raise ValueError(f"{what} {path} is larger than {max_bytes:,} bytes; refused")
    return data


def json_depth(data: bytes) -> int:
    """The deepest nesting of ``[``/``{`` in the JSON text ``data`` (strings skipped), without parsing it."""
    text = _STRING.sub(b'""', data)
    depth = deepest = 0
    for m in re.finditer(rb"[\[\]{}]", text):
        if m.group() in (b"[", b"{"):
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def read_json(
    path: str,
    what: str = "resume",
    folder: str | None = None,
    max_bytes: int = MAX_JSON_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
    obj: bool = True,
) -> Any:
    """The JSON value in ``path`` (an object unless ``obj`` is False), read with the bounds above.

    ValueError ``"<what>: cannot read <path>: ..."`` if missing, unreadable, too large, too deep,
    not JSON, or not an object.
    """
    try:
        data = read_bytes(path, max_bytes, folder, "file")
    except (OSError, ValueError) as e:
        raise ValueError(f"{what}: cannot read {path}: {e}") from None
    if json_depth(data) > max_depth:
        raise ValueError(f"{what}: cannot read {path}: JSON nested deeper than {max_depth} levels; refused")
    try:
        out = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as e:
        raise ValueError(f"{what}: cannot read {path}: {type(e).__name__}: {e}") from None
    if obj and not isinstance(out, dict):
        raise ValueError(f"{what}: {path} is not a JSON object")
    return out


def registered_env_ids() -> tuple[str, ...]:
    """The uavtrack env ids (:data:`uavtrack_env.ENV_IDS`, the one list)."""

    return tuple(uavtrack_env.ENV_IDS)


def check_env_id(env_id: object, where: str) -> str:
    """``env_id`` if it is one of :func:`registered_env_ids` (exactly: no ``module:`` prefix, no path);
    ValueError naming ``where`` otherwise. Call it before ``gym.make`` on an id read from a file."""
    ids = registered_env_ids()
    if not isinstance(env_id, str) or env_id not in ids:
        raise ValueError(f"{where}: env_id = {str(env_id)[:200]!r} is not a uavtrack env id (one of {list(ids)})")
    return env_id


def child(folder: str, *parts: str, where: str = "path") -> str:
    """``os.path.join(folder, *parts)`` if it stays inside ``folder`` (no absolute part, no ``..``
    out of it, no link out of it); ValueError naming ``where`` otherwise."""
    for p in parts:
        if not isinstance(p, str) or not p or os.path.isabs(p) or "\x00" in p:
            raise ValueError(f"{where}: {p!r} is not a relative name; refused")
    path = os.path.join(folder, *parts)
    if not inside(path, folder):
        raise ValueError(f"{where}: {path} leaves {folder}; refused")
    return path


def replace_dir(tmp: str, target: str) -> None:
    """Put the complete folder ``tmp`` at ``target`` by renames (``os.replace``), replacing what was there.

    An existing ``target`` is first renamed aside, then removed; at every moment each file
    is either the old or the new, complete version.
    """
    if not os.path.exists(target):
        os.replace(tmp, target)
        return
    old = tmp + ".old"
    shutil.rmtree(old, ignore_errors=True)
    os.replace(target, old)
    os.replace(tmp, target)
    shutil.rmtree(old, ignore_errors=True)


def write_folder(folder: str, write: Callable[[str], object]) -> str:
    """Create ``folder`` atomically: ``write(tmp)`` fills a temporary folder beside it, which then
    replaces ``folder`` (:func:`replace_dir`), so a reader never sees it half-written. On an error the
    temporary folder is removed and ``folder`` is left as it was. Returns ``folder``."""
    parent, name = os.path.split(os.path.abspath(folder))
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    try:
        write(tmp)
        replace_dir(tmp, os.path.join(parent, name))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def write_json(path: str, obj: Any) -> None:
    """Write ``obj`` (JSON-able) to ``path`` atomically (a temporary file beside it, then ``os.replace``)."""
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=2)
    os.replace(tmp, path)
