#!/usr/bin/env python3
"""The rows of docs/calibration.md's table "How well each way works", from the tables
`tools/vehicle-study.sh VEHICLE.ssv OUT` writes (OUT/<case>.md, OUT/<case>.txt).

    tools/vehicle-summary.py OUT "vehicle name"

Per way of calibrating: false alarms over the healthy runs, single failures of 50 % or
more named right, both dampers of 50 % or more named "both", single 30 % failures named
right, and the median time from onset to alarm by speed (where the case has an onset)."""

import re
import sys
from pathlib import Path

CASES = (("out-of-the-box", "shipped reference (Minden–Deutz), forced", None),
         ("model", "`bogie calibrate` (model)", "model-onset"),
         ("healthy", "`--healthy` recordings + model signatures", None),
         ("healthy-rule", "`--healthy` recordings, rule", None),
         ("learn-model", "`learn_time` 150 s + model signatures", "learn-model"),
         ("learn-rule", "`learn_time` 150 s, rule", "learn-rule"))


def counts(md):
    """{(kind, right, runs)}: the compact table's cells summed by kind."""
    lines = [l for l in md.read_text().splitlines() if l.startswith("| ")]
    head = [h.strip() for h in lines[0].strip().strip("|").split("|")]
    tot = {}
    for line in lines[1:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0].startswith("---") or not cells[0][0].isdigit():
            continue
        for h, c in zip(head[1:], cells[1:]):
            m = re.match(r"(\d+)/", c)
            if not m:
                continue
            kind = ("healthy" if h == "healthy" else "both30" if h == "both 30/30%" else
                    "both" if h.startswith("both") else "single30" if "30%" in h else "single")
            k, n = tot.get(kind, (0, 0))
            tot[kind] = (k + int(m[1]), n + 5)
    return tot


def onset(txt):
    m = re.search(r"onset → alarm, median over failures >= 50 % \(s\): (.*)", txt.read_text())
    return ", ".join(t for _, t in re.findall(r"(\d+): ([0-9.]+|–)", m[1])) if m else None


def main():
    out, vehicle = Path(sys.argv[1]), sys.argv[2]
    for case, how, with_onset in CASES:
        md = out / f"{case}.md"
        if not md.exists():
            continue
        t = counts(md)
        f = lambda k: "{}/{}".format(*t.get(k, (0, 0)))
        times = onset(out / f"{with_onset}.txt") if with_onset else None
        if times and with_onset == "model-onset":
            times += " (onset 12 s)"
        print(f"| {vehicle} | {how} | {f('healthy')} | {f('single')} | {f('both')} | {f('single30')} | {times or '–'} |")


if __name__ == "__main__":
    main()
