"""The benchmarks that read what is on disk: `aia bench compare` (sessions), `report`, `archive`,
`pack`, `unpack` and `cost` (sweep directories) and `presets` (their parsers: aia_engine.cli.bench). They load no
torch, and only `presets` the simulator (it checks each preset's teacher profiles)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from aia_engine.bench.compare import compare_sessions, write_comparison
from aia_engine.bench.sweep.carry import pack, unpack
from aia_engine.bench.sweep.config import load_sweep, preset_names
from aia_engine.bench.sweep.cost import PHASES, sweep_costs
from aia_engine.bench.sweep.report import collect_pages, write_report
from aia_engine.bench.sweep.store import RESULT, SweepStore
from aia_engine.cli.common import CliError, _paper_results, _say, _write_json, console, literal


def cmd_bench_compare(args: argparse.Namespace) -> int:
    result = compare_sessions([Path(p) for p in args.sessions], _paper_results())
    write_comparison(result, Path(args.out), args.note or "")
    console.print(f"wrote {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def cmd_bench_presets(args: argparse.Namespace) -> int:
    table = Table(title="Sweep presets (`aia bench sweep PRESET`)", title_justify="left")
    counts = ("cells", "shared bases", "tasks", "seeds")
    for col in ("preset", *counts, "methods", "what"):
        table.add_column(col, justify="right" if col in counts else "left")
    for name in preset_names():
        sweep = load_sweep(name)
        cells = sweep.cells
        table.add_row(
            name, str(len(cells)), str(len(sweep.bases)), str(len({c.task for c in cells})),
            str(len({c.seed for c in cells})), ", ".join(dict.fromkeys(c.method for c in cells)),
            sweep.description,
        )
    console.print(table)
    return 0


def _require_sweep_dirs(dirs: list[str]) -> None:
    missing = [d for d in dirs if not (Path(d) / "sweeps").is_dir()]
    if missing:
        raise CliError(
            f"{', '.join(missing)}: not a sweep directory (no sweeps/ in it); "
            "run `aia bench sweep` first"
        )


def cmd_bench_report(args: argparse.Namespace) -> int:
    _require_sweep_dirs(args.sweep_dirs)
    pages = collect_pages([Path(d) for d in args.sweep_dirs], args.sweep)
    if not pages:
        raise CliError(f"no sweep named {', '.join(args.sweep)} in {', '.join(args.sweep_dirs)}")
    for path in write_report(pages, Path(args.out), _paper_results()):
        _say(f"wrote {path}")
    return 0


def cmd_bench_archive(args: argparse.Namespace) -> int:
    _require_sweep_dirs([args.sweep_dir])
    source, out = Path(args.sweep_dir), Path(args.out)
    if out.resolve() == source.resolve():
        raise CliError(f"{out}: the archive must be another directory than the sweep")
    copied = SweepStore(source).archive(out, commit=args.commit)
    results = sum(p.name == RESULT for p in copied)
    _say(f"archived {results} finished cell(s) of {source} into {out} (no sessions)")
    return 0


def cmd_bench_pack(args: argparse.Namespace) -> int:
    _require_sweep_dirs([args.sweep_dir])
    dirs = pack(SweepStore(Path(args.sweep_dir)), Path(args.out), args.commit)
    size = Path(args.out).stat().st_size / 2**20
    _say(f"packed {len(dirs)} unfinished cell and base director(ies) of {args.sweep_dir} into {args.out} ({size:.1f} MiB)")
    return 0


def cmd_bench_unpack(args: argparse.Namespace) -> int:
    carried = unpack(Path(args.pack), SweepStore(Path(args.dir)), args.commit)
    _say(f"unpacked {len(carried['dirs'])} director(ies) packed {carried['packed_at']} into {args.dir}")
    return 0


def cmd_bench_cost(args: argparse.Namespace) -> int:
    _require_sweep_dirs([args.sweep_dir])
    costs = sweep_costs(Path(args.sweep_dir))
    for kind, rows in (("base", costs["median_base"]), ("cell", costs["median_cell"])):
        for name, m in rows.items():
            parts = ", ".join(f"{phase} {m[phase]:.0f} s" for phase in PHASES if m[phase])
            console.print(f"median {kind} {literal(name)} (n={m['n']}): {m['total']:.0f} s ({parts})")
    again = costs["made_again_bases"]
    made = f", {costs['made_again_seconds'] / 3600:.2f} h of it making {again} base(s) again" if again else ""
    console.print(f"total {costs['total_seconds'] / 3600:.2f} h of session time{made}")
    _write_json(args.json, costs)
    return 0
