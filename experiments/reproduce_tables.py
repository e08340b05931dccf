"""The published benchmark folders: their manifest, the commands that reproduce them, and a bitwise check.

    python -m experiments.reproduce_tables list                      # every folder, its command, its sha256
    python -m experiments.reproduce_tables manifest [--overwrite]    # docs/published_tables.csv and .md
    python -m experiments.reproduce_tables manifest --check          # exit 1 if the committed manifest is stale
    python -m experiments.reproduce_tables check results/wind-test/UAVTrack-Wind-v0 \
        [--record docs/published_tables_verified.csv]

A published folder is a folder under ``results/`` holding an ``episodes.csv`` (``evaluate.py --out``; the README
and the model cards in ``agents/pretrained/`` cite them). Everything about how it was made is read from its
``summary.json`` (:func:`agents.harness.benchmark.run_benchmark` wrote it): the options (``options``: the flags
of ``evaluate.py``, :class:`~agents.harness.benchmark.BenchmarkOptions`), and per env id the policies in order
(``provenance.policies``: a baseline by name, a factory by spec, an agent by its path and the SHA-256 of its
files). The reproducing command is derived from those (:func:`command`): the recorded options, with

- old policy names resolved through the harness's table of renamed labels
  (:data:`agents.harness.episodes.RENAMED`; the label, the ``policy`` column, is kept);
- each agent found by the SHA-256 of its files (its recorded path first, then every agent folder under
  ``agents/pretrained/``: a folder renamed since, ``study/`` -> ``ppo-v1-study/``, still resolves);
- the output options (:data:`OUTPUT_OPTIONS`) set for a reproduction: no plots, no progress bar, nothing
  appended to ``results/``, the output into ``runs/reproduce/...``.

``check FOLDER`` reruns the folder through :func:`~agents.harness.benchmark.run_benchmark` with those options in
a temporary directory (never in ``results/``), on ``--workers`` processes (default 1; the harness's results do
not depend on it), and compares the new ``episodes.csv`` with the published one byte for byte: exit 0 on a
match, 1 on a mismatch (which rows and columns differ, the largest absolute and relative difference per
column, whether an end reason changed), 2 on bad input (one line). ``--record CSV`` appends one row per check
(:data:`RECORD_COLUMNS`).

``manifest`` writes ``docs/published_tables.csv`` (:data:`MANIFEST_COLUMNS`, one row per folder) and
``docs/published_tables.md`` (the same as a table); like the study scripts it replaces neither file when it
differs unless ``--overwrite`` is given (an identical file is left as it is). ``manifest --check`` names the
folders whose row is missing, stale or gone.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import shlex
import sys
import tempfile
import time
from typing import Any

from agents.cli import OneLineParser, run_main, set_torch_threads
from agents.files.safeio import read_json
from agents.harness.benchmark import BenchmarkOptions, run_benchmark
from agents.harness.episodes import PRETRAINED_DIR, RENAMED, is_import_spec, is_registered, parse_spec
from agents.harness.results import sha256

PROG = "python -m experiments.reproduce_tables"
RESULTS = "results"
"""The published folders' root (relative to the working directory: run from the checkout's root)."""
MANIFEST_CSV = os.path.join("docs", "published_tables.csv")
MANIFEST_MD = os.path.join("docs", "published_tables.md")
REPRODUCE_OUT = os.path.join("runs", "reproduce")
"""Where the listed commands write (``runs/`` is never committed); ``check`` writes into a temporary folder."""
OUTPUT_OPTIONS = {
    "overwrite": False,
    "plots": False,
    "progress_bar": False,
    "append_results": None,
    "results_note": "",
    "ray_address": None,
    "ray_cpus": None,
}
"""The options of a reproduction that differ from the record's: they change what is written beside
``episodes.csv`` (plots, the shared results rows) and how it is shown, never a row of it (``out`` is set too)."""
MANIFEST_COLUMNS = ("folder", "episodes_csv_sha256", "rows", "env_id", "env_kwargs", "policies", "seeds", "command")
RECORD_COLUMNS = (
    "folder",
    "commit",
    "date_utc",
    "match",
    "rows_differing",
    "largest_abs_diff",
    "largest_rel_diff",
    "largest_rel_column",
    "end_reasons_changed",
    "seconds",
)


# --------------------------------------------------------------------------- reading a folder
def published_folders(root: str = RESULTS) -> list[str]:
    """Every folder under ``root`` that holds an ``episodes.csv``, sorted (paths as ``root/...``)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        if "episodes.csv" in filenames:
            out.append(dirpath)
    return sorted(out)


def _name(folder: str) -> str:
    """The folder as the manifest names it: relative to the working directory, with ``/``."""
    return os.path.relpath(folder).replace(os.sep, "/")


def read_record(folder: str) -> dict[str, Any]:
    """``summary.json`` of a published folder; FileNotFoundError / ValueError (one line) for anything else."""
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{folder}: no such folder")
    for name in ("episodes.csv", "summary.json"):
        if not os.path.isfile(os.path.join(folder, name)):
            raise FileNotFoundError(f"{folder}: holds no {name} (not a benchmark folder, evaluate.py --out)")
    record = read_json(os.path.join(folder, "summary.json"), "benchmark summary")
    for key in ("options", "provenance"):
        if not isinstance(record.get(key), dict):
            raise ValueError(f"{folder}/summary.json has no {key!r}: not written by the harness")
    return record


def _agent_folders(root: str = PRETRAINED_DIR) -> list[str]:
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        if "agent.json" in filenames:
            out.append(dirpath)
    return out


def _files_match(folder: str, files: dict[str, str]) -> bool:
    return bool(files) and all(
        os.path.isfile(os.path.join(folder, f)) and sha256(os.path.join(folder, f)) == h for f, h in files.items()
    )


def find_agent(origin: dict, recorded: str | None, cwd: str | None) -> str:
    """The folder (relative to the working directory when inside it) whose files have the SHA-256 that
    ``origin`` (``provenance.policies[env][label]``) records: the recorded target ``recorded``, the recorded
    absolute path taken relative to the recording's ``cwd``, then every agent folder under ``agents/pretrained``."""
    files = origin.get("files") or {}
    path = str(origin.get("path", ""))
    candidates = []
    for p in (recorded, os.path.relpath(path, cwd) if cwd and os.path.isabs(path) else None, path):
        if p:
            candidates.append(os.path.dirname(p) if p.endswith(".zip") else p)
    candidates += _agent_folders()
    for c in dict.fromkeys(candidates):
        if os.path.isdir(c) and _files_match(c, files):
            rel = os.path.relpath(c)
            return rel if not rel.startswith("..") else os.path.abspath(c)
    raise ValueError(
        f"agent {path or recorded!r}: no folder holds files with its recorded SHA-256 "
        f"({', '.join(f'{f} {h[:12]}' for f, h in files.items()) or 'none recorded'}); it cannot be reproduced"
    )


def current_target(target: str) -> str:
    """Today's name of a recorded policy target (:data:`agents.harness.episodes.RENAMED`)."""
    if target in RENAMED:
        return parse_spec(RENAMED[target])[1]  # a renamed label (-> its factory) or a renamed factory
    return target


def policies_of(record: dict) -> list[str]:
    """The ``--policies`` that reproduce the record, in its order, each ``label=target`` unless the target
    alone gives the label: from ``provenance.policies`` (the same on every env id of the record)."""
    prov = record["provenance"]
    per_env = prov.get("policies") or {}
    if not per_env:
        raise ValueError("summary.json records no policies (provenance.policies)")
    recorded = {}
    for spec in record["options"].get("policies") or []:
        label, target = spec.split("=", 1) if "=" in spec else (None, spec)
        recorded[label if label is not None else spec] = target
    lists = []
    for origins in per_env.values():
        specs = []
        for label, origin in origins.items():
            kind = origin.get("kind")
            if kind == "registered":
                target = current_target(origin["name"])
            elif kind == "factory":
                target = current_target(origin["spec"])
            elif kind == "agent":
                target = find_agent(origin, recorded.get(label), prov.get("cwd"))
            else:
                raise ValueError(f"policy {label!r}: recorded as {kind!r}, which no command can name")
            specs.append(target if _bare_label(target) == label else f"{label}={target}")
        lists.append(specs)
    if any(s != lists[0] for s in lists):
        raise ValueError("the record's env ids ran different policies: reproduce them one env id at a time")
    return lists[0]


def _bare_label(target: str) -> str | None:
    """The label the harness gives ``target`` given alone (None for a path: always labelled explicitly)."""
    return parse_spec(target)[0] if is_registered(target) or is_import_spec(target) else None


def options_of(record: dict, out: str, workers: int | None = None) -> BenchmarkOptions:
    """The :class:`BenchmarkOptions` that reproduce the record into ``out`` (module docstring)."""
    known = {f.name for f in dataclasses.fields(BenchmarkOptions)}
    recorded = record["options"]
    unknown = sorted(set(recorded) - known)
    if unknown:
        raise ValueError(f"summary.json records options today's harness lacks: {', '.join(unknown)}")
    kw = {k: v for k, v in recorded.items() if k in known}
    kw.update(OUTPUT_OPTIONS, out=out, policies=policies_of(record))
    if workers is not None:
        kw["workers"] = workers
    return BenchmarkOptions(**kw)


def _flags(opts: BenchmarkOptions) -> list[str]:
    """``evaluate.py``'s flags for every option that differs from its default (agents.cli.build_parser's
    spelling: ``--env-ids``, ``--no-plots``, a dict as JSON)."""
    args: list[str] = []
    for f in dataclasses.fields(opts):
        v = getattr(opts, f.name)
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if v == default and f.name != "out":
            continue
        flag = "--" + f.name.replace("_", "-")
        if isinstance(v, bool):
            args.append(flag if v else "--no-" + f.name.replace("_", "-"))
        elif isinstance(v, list):
            args += [flag, *map(str, v)]
        elif isinstance(v, dict):
            args += [flag, json.dumps(v, sort_keys=True)]
        elif v is not None:
            args += [flag, str(v)]
    return args


def reproduce_out(folder: str) -> str:
    """``runs/reproduce/<the folder under results/>``: where the listed command writes."""
    name = _name(folder)
    name = name.split("/", 1)[1] if name.startswith(RESULTS + "/") else os.path.basename(os.path.normpath(folder))
    return f"{REPRODUCE_OUT}/{name}".replace(os.sep, "/")


def command(folder: str, record: dict | None = None) -> str:
    """The ``python evaluate.py ...`` line that writes the folder's ``episodes.csv`` again."""
    record = record if record is not None else read_record(folder)
    opts = options_of(record, reproduce_out(folder))
    return shlex.join(["python", "evaluate.py", *_flags(opts)])


def count_rows(path: str) -> int:
    with open(path, newline="") as f:
        return sum(1 for _ in csv.reader(f)) - 1


def manifest_row(folder: str) -> dict[str, str]:
    """One row of the manifest (:data:`MANIFEST_COLUMNS`)."""
    record = read_record(folder)
    episodes = os.path.join(folder, "episodes.csv")
    env_ids = record["options"].get("env_ids") or list(record["provenance"].get("envs", {}))
    seeds = record.get("seeds") or []
    policies = policies_of(record)
    return {
        "folder": _name(folder),
        "episodes_csv_sha256": sha256(episodes),
        "rows": str(count_rows(episodes)),
        "env_id": " ".join(env_ids),
        "env_kwargs": json.dumps(record["options"].get("env_kwargs") or {}, sort_keys=True),
        "policies": " ".join(parse_spec(p)[0] for p in policies),
        "seeds": f"{seeds[0]}-{seeds[-1]}" if seeds else "",
        "command": command(folder, record),
    }


def manifest(root: str = RESULTS) -> list[dict[str, str]]:
    return [manifest_row(f) for f in published_folders(root)]


def manifest_csv(rows: list[dict[str, str]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=MANIFEST_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def manifest_markdown(rows: list[dict[str, str]]) -> str:
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = [
        "# Published benchmark folders",
        "",
        f"Generated by `{PROG} manifest` (do not edit): one row per folder under `results/` that holds",
        "an `episodes.csv`, the same rows as `published_tables.csv`. Each command is derived from the folder's",
        "`summary.json` (its options and policies; agents found by the SHA-256 of their files, renamed policies by",
        "their new names) and writes an `episodes.csv` that should equal the published one byte for byte;",
        f"`{PROG} check <folder>` reruns it in a temporary folder and compares",
        "(the checks so far: `published_tables_verified.csv`).",
        "",
        "| folder | episodes.csv sha256 | rows | env id | env kwargs | policies | seeds | command |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['folder']}` | `{r['episodes_csv_sha256']}` | {r['rows']} | {r['env_id']} | "
            f"`{cell(r['env_kwargs'])}` | {r['policies']} | {r['seeds']} | `{cell(r['command'])}` |"
        )
    return "\n".join(lines) + "\n"


def stale_folders(manifest_path: str = MANIFEST_CSV, root: str = RESULTS) -> list[str]:
    """The folders whose manifest row is missing, differs from today's files, or names no published folder."""
    with open(manifest_path, newline="") as f:
        committed = {r["folder"]: r for r in csv.DictReader(f)}
    fresh = {r["folder"]: r for r in manifest(root)}
    out = [f"{name}: not in the manifest" for name in fresh if name not in committed]
    for name, row in fresh.items():
        if name in committed:
            changed = [c for c in MANIFEST_COLUMNS if committed[name].get(c) != row[c]]
            if changed:
                out.append(f"{name}: {', '.join(changed)} changed")
    out += [f"{name}: in the manifest, not under {root}" for name in committed if name not in fresh]
    return out


def write_manifest(rows, csv_path: str = MANIFEST_CSV, md_path: str = MANIFEST_MD, overwrite: bool = False) -> list:
    """Write both files; a differing existing file is refused (ValueError) unless ``overwrite``. Returns the
    paths written (an identical file is not rewritten)."""
    texts = {csv_path: manifest_csv(rows), md_path: manifest_markdown(rows)}
    changed = []
    for path, text in texts.items():
        if os.path.exists(path):
            with open(path) as f:
                if f.read() == text:
                    continue
            if not overwrite:
                raise ValueError(f"{path} exists and differs: refused (pass --overwrite to replace it)")
        changed.append(path)
    for path in changed:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", newline="") as f:
            f.write(texts[path])
    return changed


# --------------------------------------------------------------------------- comparing
def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def compare_episodes(published: str, new: str) -> dict[str, Any]:
    """Compare two ``episodes.csv``: ``{"match": bytes equal, "header": (old, new) or None, "rows": (n_old,
    n_new), "differing": [(row index, policy, episode, [columns])], "columns": {column: {"rows", "max_abs",
    "max_rel"}}, "end_reasons_changed": n}``. Rows are compared in order (the harness writes them in job order);
    two NaNs are equal; a relative difference is ``|a - b| / max(|a|, |b|)``."""
    with open(published, "rb") as f:
        a_bytes = f.read()
    with open(new, "rb") as f:
        b_bytes = f.read()
    a = list(csv.reader(io.StringIO(a_bytes.decode())))
    b = list(csv.reader(io.StringIO(b_bytes.decode())))
    out: dict[str, Any] = {
        "match": a_bytes == b_bytes,
        "header": None if a[:1] == b[:1] else (a[:1], b[:1]),
        "rows": (len(a) - 1, len(b) - 1),
        "differing": [],
        "columns": {},
        "end_reasons_changed": 0,
    }
    header = a[0] if a else []
    if out["header"] is not None:
        return out
    idx = {c: header.index(c) for c in ("policy", "episode", "end_reason") if c in header}
    for i, (ra, rb) in enumerate(zip(a[1:], b[1:], strict=False)):
        cols = []
        for j, (x, y) in enumerate(zip(ra, rb, strict=False)):
            if x == y:
                continue
            col = header[j] if j < len(header) else str(j)
            cols.append(col)
            st = out["columns"].setdefault(col, {"rows": 0, "max_abs": 0.0, "max_rel": 0.0})
            st["rows"] += 1
            fx, fy = _number(x), _number(y)
            if fx is None or fy is None or math.isnan(fx) or math.isnan(fy):
                if not (fx is not None and fy is not None and math.isnan(fx) and math.isnan(fy)):
                    st["max_abs"] = st["max_rel"] = math.inf  # a text or NaN against a number
                continue
            d = abs(fx - fy)
            st["max_abs"] = max(st["max_abs"], d)
            st["max_rel"] = max(st["max_rel"], d / max(abs(fx), abs(fy)))
        if len(ra) != len(rb):
            cols.append("(row length)")
        if cols:
            pol = ra[idx["policy"]] if "policy" in idx else "?"
            ep = ra[idx["episode"]] if "episode" in idx else "?"
            out["differing"].append((i, pol, ep, cols))
            if "end_reason" in cols:
                out["end_reasons_changed"] += 1
    return out


def report(cmp: dict[str, Any], published: str, new: str, max_rows: int = 10) -> str:
    """The mismatch in words: header, row counts, the differing rows (the first ``max_rows``), per column."""
    if cmp["match"]:
        return f"episodes.csv matches byte for byte ({cmp['rows'][0]} rows)"
    lines = [f"episodes.csv differs: {published} ({cmp['rows'][0]} rows) vs the rerun's ({cmp['rows'][1]} rows)"]
    if cmp["header"] is not None:
        lines.append(f"  header: published {cmp['header'][0]}, rerun {cmp['header'][1]}")
        return "\n".join(lines)
    if cmp["rows"][0] != cmp["rows"][1]:
        lines.append(f"  row counts differ: {cmp['rows'][0]} published, {cmp['rows'][1]} rerun")
    diff = cmp["differing"]
    lines.append(f"  {len(diff)} rows differ; end reasons changed in {cmp['end_reasons_changed']}")
    per_policy: dict[str, tuple[int, set]] = {}
    for _, pol, _, cols in diff:
        n, seen = per_policy.get(pol, (0, set()))
        per_policy[pol] = (n + 1, seen | set(cols))
    for pol, (n, seen) in per_policy.items():
        lines.append(f"  policy {pol}: {n} rows differ, in {', '.join(sorted(seen))}")
    for i, pol, ep, cols in diff[:max_rows]:
        lines.append(f"  row {i} (line {i + 2}; policy {pol}, episode {ep}): {', '.join(cols)}")
    if len(diff) > max_rows:
        lines.append(f"  ... and {len(diff) - max_rows} more rows")
    for col, st in cmp["columns"].items():
        big = f"largest |diff| {st['max_abs']:.3g}, relative {st['max_rel']:.3g}"
        lines.append(f"  column {col}: {st['rows']} rows, {big}")
    if not diff and cmp["rows"][0] == cmp["rows"][1]:
        lines.append("  every field is equal as text: the bytes differ in line endings or quoting")
    return "\n".join(lines)


def _largest(cmp: dict[str, Any]) -> tuple[float, float, str]:
    cols = cmp["columns"]
    if not cols:
        return 0.0, 0.0, ""
    worst = max(cols, key=lambda c: cols[c]["max_rel"])
    return max(st["max_abs"] for st in cols.values()), cols[worst]["max_rel"], worst


def _config_changes(old: Any, new: Any, path: str = "") -> list[str]:
    """The leaves where two recorded env configurations differ (``a.b.c``)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            out += _config_changes(old.get(k), new.get(k), f"{path}.{k}" if path else k)
        return out
    return [] if old == new else [path]


def check(folder: str, record_csv: str | None = None, workers: int = 1) -> int:
    """Rerun ``folder`` in a temporary directory and compare (module docstring): 0 match, 1 mismatch."""
    from agents.files.saving import git_commit  # lazy: saving imports SB3 and torch

    record = read_record(folder)
    published = os.path.join(folder, "episodes.csv")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="reproduce-") as tmp:
        out = os.path.join(tmp, "run")
        opts = options_of(record, out, workers=workers)
        print(f"{_name(folder)}: {shlex.join(['python', 'evaluate.py', *_flags(opts)])}", flush=True)
        result = run_benchmark(opts)
        new = os.path.join(out, "episodes.csv")
        cmp = compare_episodes(published, new)
        text = report(cmp, published, new)
        if not cmp["match"]:
            envs_old = record["provenance"].get("envs", {})
            for env_id, origin in result["provenance"]["envs"].items():
                changes = _config_changes(envs_old.get(env_id, {}).get("config"), origin.get("config"))
                if changes:
                    text += f"\n  {env_id}'s configuration differs from the recorded one at: {', '.join(changes)}"
    seconds = time.perf_counter() - t0
    print(text)
    print(f"{_name(folder)}: {'match' if cmp['match'] else 'MISMATCH'} in {seconds:.0f} s")
    if record_csv:
        big_abs, big_rel, col = _largest(cmp)
        row = {
            "folder": _name(folder),
            "commit": git_commit() or "",
            "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "match": "yes" if cmp["match"] else "no",
            "rows_differing": len(cmp["differing"]),
            "largest_abs_diff": f"{big_abs:.6g}",
            "largest_rel_diff": f"{big_rel:.6g}",
            "largest_rel_column": col,
            "end_reasons_changed": cmp["end_reasons_changed"],
            "seconds": f"{seconds:.0f}",
        }
        new_file = not os.path.exists(record_csv) or os.path.getsize(record_csv) == 0
        with open(record_csv, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=RECORD_COLUMNS, lineterminator="\n")
            if new_file:
                w.writeheader()
            w.writerow(row)
    return 0 if cmp["match"] else 1


# --------------------------------------------------------------------------- the command
def main(argv=None) -> int:
    ap = OneLineParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p_list = sub.add_parser("list", help="every published folder, its command and its episodes.csv sha256")
    p_man = sub.add_parser("manifest", help=f"write {MANIFEST_CSV} and {MANIFEST_MD}")
    p_man.add_argument("--overwrite", action="store_true", help="replace the files when they differ")
    p_man.add_argument("--check", action="store_true", help="write nothing; exit 1 naming the stale folders")
    p_check = sub.add_parser("check", help="rerun a folder in a temporary directory, compare episodes.csv")
    p_check.add_argument("folder", help="a published folder (holding episodes.csv and summary.json)")
    p_check.add_argument("--record", help="append one row (folder, commit, date, match, differences) to this CSV")
    p_check.add_argument("--workers", type=int, default=1, help="processes (results do not depend on it)")
    for p in (p_list, p_man):
        p.add_argument("--results", default=RESULTS, help="the published folders' root")
    args = ap.parse_args(argv)

    def run() -> int:
        if args.cmd == "check":
            set_torch_threads()
            return check(args.folder, args.record, args.workers)
        if not os.path.isdir(args.results):
            raise FileNotFoundError(f"{args.results}: no such folder (run from the checkout's root)")
        if args.cmd == "list":
            for r in manifest(args.results):
                print(f"{r['folder']}  {r['episodes_csv_sha256']}  ({r['rows']} rows)\n    {r['command']}")
            return 0
        if args.check:
            stale = stale_folders(MANIFEST_CSV, args.results)
            for line in stale:
                print(f"{MANIFEST_CSV} is stale: {line}")
            if stale:
                print(f"regenerate it: {PROG} manifest --overwrite")
            return 1 if stale else 0
        written = write_manifest(manifest(args.results), overwrite=args.overwrite)
        print(f"wrote {', '.join(written)}" if written else f"{MANIFEST_CSV} and {MANIFEST_MD} are up to date")
        return 0

    return run_main(PROG, run)


if __name__ == "__main__":
    sys.exit(main())
