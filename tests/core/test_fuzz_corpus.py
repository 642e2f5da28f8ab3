"""The libFuzzer harnesses (fuzz/fuzz_ctrl.c, fuzz/fuzz_pycan_msgpack.c, on
the C test harness, tests/harness) replay their checked-in seed corpus (fuzz/corpus/)
in every `make test`, so a regression in the frame handler or the msgpack
codec shows up without a fuzzing run; `make fuzz` (CI: 60 s per harness)
searches beyond the seeds.

Pass criterion: each harness, built with -fsanitize=fuzzer,address,undefined,
runs every seed (-runs=0) and exits 0: no crash, no sanitizer report, no
invariant violation. Needs clang and its runtimes (Debian: clang
libclang-rt-14-dev)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from helpers import BUILD, ROOT, built

pytestmark = pytest.mark.unit

HARNESSES = ["ctrl", "pycan_msgpack"]


@pytest.fixture(scope="module")
def harnesses():
    """The harnesses `make test` built (when clang is installed)."""
    if shutil.which("clang") is None:
        pytest.fail("clang not found: install clang and libclang-rt-14-dev (the fuzzer runtime)")
    for name in HARNESSES:
        built(f"fuzz/fuzz_{name}")


@pytest.mark.parametrize("name", HARNESSES)
def test_seed_corpus_replays_clean(harnesses, name):
    corpus = ROOT / "fuzz" / "corpus" / name
    seeds = sorted(corpus.iterdir())
    assert seeds, f"no seeds in {corpus} (make fuzz-corpus)"
    artifacts = BUILD / "fuzz" / "artifacts"
    artifacts.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([str(BUILD / "fuzz" / f"fuzz_{name}"), "-runs=0",
                        f"-artifact_prefix={artifacts}/{name}-seed-", str(corpus)],
                       capture_output=True, text=True, timeout=300, cwd=BUILD)
    assert r.returncode == 0, f"fuzz_{name} failed on its seeds:\n{r.stderr[-4000:]}"
    assert "INITED" in r.stderr
