"""The command line's progress display: stage lines, Ipopt's iterations as they go, and a
bar over the simulation (on a terminal: one line rewritten; otherwise every tenth line)."""
from __future__ import annotations

import sys


class Progress:
    """Stage lines, Ipopt's iterations as they go, and a bar over the simulation."""

    def __init__(self, stream=sys.stderr, enabled=True):
        self.s = stream
        self.on = enabled
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.open_line = False
        self.last_bar = -1

    def _end_line(self):
        if self.open_line:
            self.s.write("\n")
            self.open_line = False

    def __call__(self, event, **info):
        if not self.on:
            return
        if event == "stage":
            self._end_line()
            self.s.write(f"[{info['name']}]\n")
        elif event == "plan_iter":
            it, obj, inf = info.get("iteration"), info.get("objective"), info.get("inf_pr")
            text = f"  ipopt iter {it:4d}  objective {obj: .6e}" + (
                f"  inf_pr {inf:.1e}" if inf is not None else "")
            if self.tty:
                self.s.write("\r" + text)
                self.open_line = True
            elif it % 10 == 0:
                self.s.write(text + "\n")
        elif event == "track":
            pct = int(100 * info.get("fraction", 0))
            if pct == self.last_bar or (not self.tty and pct % 25):
                return
            self.last_bar = pct
            bar = "#" * (pct // 4) + "." * (25 - pct // 4)
            if self.tty:
                self.s.write(f"\r  simulate [{bar}] {pct:3d}%")
                self.open_line = True
            else:
                self.s.write(f"  simulate [{bar}] {pct:3d}%\n")
        elif event == "done":
            self._end_line()
        self.s.flush()
