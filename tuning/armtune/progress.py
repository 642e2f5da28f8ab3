"""Progress of many trials: a tqdm bar on a terminal, one line per trial
otherwise (a log, CI), each failed trial with its reason."""

from __future__ import annotations

import sys


class Progress:
    def __init__(self, total: int | None, desc: str, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.n = 0
        self.total = total
        self.failed = 0
        self.bar = None
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, file=self.stream, unit="trial", dynamic_ncols=True)

    def __call__(self, what: str, result: dict) -> None:
        self.n += 1
        bad = result["status"] != "ok"
        self.failed += bad
        text = f"{what}: {result.get('label') or ''} {result['status']}" + (
            f" ({result['reason']})" if bad else "")
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"failed {self.failed}", refresh=False)
            if bad:
                self.bar.write(text, file=self.stream)
        else:
            total = f"/{self.total}" if self.total else ""
            wall = (result.get("run") or {}).get("wall_s")
            self.stream.write(f"[{self.n}{total}] {text}" + (f" {wall:.1f} s" if wall else "") + "\n")
            self.stream.flush()

    def grow(self, n: int) -> None:
        """n more trials than announced (a run the outcome asked for)."""
        if self.total is not None:
            self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
