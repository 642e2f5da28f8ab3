"""The judges broken on purpose: each tests/mutants/judges/NAME.sed changes
one line of the Python that decides pass or fail (armrig.expect, the
scenario checks, armrig.golden, the pytest plugin, armhil.candiff,
scripts/coverage_report.py, the tree check), in a copy; the judges' own
tests run against that copy and must fail. `make mutants` runs it:

    python scripts/judge_mutants.py [NAME ...]      # all of them by default

A mutant file: `# file: PATH` (the source it changes), optionally
`# tests: PATH ...` (what must catch it; default: the judges' unit tests,
JUDGE_TESTS), comment lines saying what the break is, then sed commands.
The copy is the package the file belongs to (or the file alone, outside a
package) in build/mutants/judges/NAME/, put first on PYTHONPATH, so that
every process the tests start imports it instead of the tree's. Before any
mutant, each set of tests runs once against the tree as it is and must pass
(a failure there would catch every mutant and prove nothing). A mutant that
changes nothing, or whose tests error out instead of failing, is a problem of
its own. One line per mutant: caught by which test, or SURVIVED; exit 0 only
when every one was caught.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "tests" / "mutants" / "judges"
OUT = ROOT / "build" / "mutants" / "judges"

#: the judges' unit tests: runs made by hand, no firmware (seconds)
JUDGE_TESTS = ("tests/rig/test_judges.py", "tests/rig/test_golden_judge.py",
               "tests/host/test_candiff.py", "tests/rig/test_coverage_report.py")


class MutantError(Exception):
    """A mutant that cannot be judged (its file, its sed, its tests)."""


@dataclass
class Mutant:
    name: str
    sed: Path
    target: Path                  # relative to ROOT
    tests: tuple[str, ...]
    what: str
    copied: Path | None = field(default=None)


def load(sed: Path) -> Mutant:
    lines = sed.read_text().splitlines()
    m = re.fullmatch(r"# file: (\S+)", lines[0] if lines else "")
    if not m:
        raise MutantError(f"{sed}: first line must be '# file: PATH'")
    target = Path(m.group(1))
    if not (ROOT / target).is_file():
        raise MutantError(f"{sed}: no such file {target}")
    tests, what = JUDGE_TESTS, []
    for ln in lines[1:]:
        if ln.startswith("# tests: "):
            tests = tuple(ln[len("# tests: "):].split())
        elif ln.startswith("# "):
            what.append(ln[2:])
    return Mutant(sed.stem, sed, target, tests, " ".join(what))


def unit_of(target: Path) -> Path:
    """What is copied: the top package containing target, or target alone."""
    d = target.parent
    if not (ROOT / d / "__init__.py").exists():
        return target
    while (ROOT / d.parent / "__init__.py").exists():
        d = d.parent
    return d


def prepare(m: Mutant, out: Path = OUT) -> Path:
    """The mutated copy in out/NAME/; returns the folder for PYTHONPATH."""
    dest = out / m.name
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    unit = unit_of(m.target)
    if unit == m.target:
        shutil.copy2(ROOT / unit, dest / unit.name)
        mutated = dest / unit.name
    else:
        shutil.copytree(ROOT / unit, dest / unit.name,
                        ignore=shutil.ignore_patterns("__pycache__"))
        mutated = dest / unit.name / m.target.relative_to(unit)
    r = subprocess.run(["sed", "-f", str(m.sed), str(ROOT / m.target)], capture_output=True, text=True)
    if r.returncode != 0:
        raise MutantError(f"{m.sed}: sed failed: {r.stderr.strip()}")
    before = (ROOT / m.target).read_text()
    if r.stdout == before:
        raise MutantError(f"{m.sed} changed nothing in {m.target} (the source moved on: fix the mutant)")
    mutated.write_text(r.stdout)
    m.copied = dest
    return dest


def changed_line(m: Mutant) -> str:
    a = (ROOT / m.target).read_text().splitlines()
    b = (m.copied / unit_of(m.target).name / m.target.relative_to(unit_of(m.target))
         if unit_of(m.target) != m.target else m.copied / m.target.name).read_text().splitlines()
    return next((y.strip() for x, y in zip(a, b) if x != y), "")


def run_tests(tests, pythonpath: Path | None) -> subprocess.CompletedProcess:
    """pytest on tests in a process of its own (its own --basetemp: several
    run at once), the mutated copy first on the path."""
    import tempfile

    env = dict(os.environ)
    env.pop("PYTEST_XDIST_WORKER", None)
    env["COLUMNS"] = "400"
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(pythonpath), env.get("PYTHONPATH")) if p)
    with tempfile.TemporaryDirectory(prefix="judge-mutant-") as tmp:
        return subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-rf", "-p", "no:cacheprovider",
                               "-p", "no:xdist", "--basetemp", str(Path(tmp) / "t"), *tests],
                              capture_output=True, text=True, cwd=ROOT, env=env, timeout=1800)


def verdict(rc: int, out: str) -> tuple[str, str]:
    """('caught', test) | ('survived', '') | ('error', why) from a pytest run."""
    if rc == 0:
        return "survived", ""
    # the session's own summary: its header at the start of a line (a test's
    # message may quote another session's, indented; with CI set pytest does
    # not cut the summary's lines, so the quote can follow the header)
    heads = list(re.finditer(r"^=+ short test summary info =+$", out, re.M))
    summary = out[heads[-1].end():] if heads else ""
    failed = re.search(r"^FAILED (\S+)", summary, re.M)
    if rc == 1 and failed:
        return "caught", failed.group(1)
    last = out.strip().splitlines()[-1] if out.strip() else f"exit {rc}"
    return "error", f"pytest exit {rc} (not a failing test: {last})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/judge_mutants.py", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help="mutants to run (default: every tests/mutants/judges/*.sed)")
    ap.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1,
                    help="mutants judged at once (default: one per core)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    files = sorted(MUTANTS.glob("*.sed"))
    if args.names:
        known = {f.stem: f for f in files}
        unknown = [n for n in args.names if n not in known]
        if unknown:
            print(f"judge_mutants: no mutant {', '.join(unknown)} (have: {', '.join(known)})",
                  file=sys.stderr)
            return 2
        files = [known[n] for n in args.names]
    try:
        mutants = [load(f) for f in files]
        for m in mutants:
            prepare(m)
    except MutantError as e:
        print(f"judge_mutants: {e}", file=sys.stderr)
        return 2
    caught = 0
    bad = []
    # one pytest per core at once (a local pool of threads, each waiting on
    # its pytest process); the lines in the mutants' order
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        sets = sorted({m.tests for m in mutants})
        for tests, r in zip(sets, pool.map(lambda t: run_tests(t, None), sets)):
            if r.returncode != 0:
                print(f"judge_mutants: the tests fail on the tree as it is ({' '.join(tests)}): fix that "
                      f"first\n{r.stdout[-3000:]}{r.stderr[-2000:]}", file=sys.stderr)
                return 2
        runs = [pool.submit(run_tests, m.tests, m.copied) for m in mutants]
        for m, fut in zip(mutants, runs):
            r = fut.result()
            what, detail = verdict(r.returncode, r.stdout + r.stderr)
            line = f"judge mutant {m.name} ({m.target}: {changed_line(m)}): "
            if what == "caught":
                caught += 1
                print(line + f"caught by {detail}", flush=True)
            else:
                bad.append(m.name)
                print(line + ("SURVIVED: every test passed" if what == "survived" else detail), flush=True)
    print(f"judge mutants: {caught} of {len(mutants)} caught"
          + (f"; not caught: {', '.join(bad)}" if bad else ""))
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
