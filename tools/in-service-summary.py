#!/usr/bin/env python3
"""The summary of the study in service: one line per vehicle over all its nuisances,
from the tables `tools/in-service-study.sh OUT` writes (OUT/<vehicle>.md).

    tools/in-service-summary.py OUT

Per vehicle: damper alarms on healthy runs (and the nuisances that raised them), failures
of 50 % or more named right (and the worst nuisance; the lines of a detector that has
learned its speed error and gain mismatch before the dampers fail apart), single failures named "both",
sensor faults named on the right channel within 3 s (and the kinds below 100 %)."""

import re
import sys
from pathlib import Path

VEHICLES = (("minden-deutz", "Minden–Deutz (shipped reference)"),
            ("regional-dmu", "regional DMU (`bogie calibrate`)"),
            ("light-highspeed", "light high-speed (`bogie calibrate`)"))


def count(cell):
    m = re.match(r"(\d+)/(\d+)", cell)
    return (int(m[1]), int(m[2])) if m else None


def rows(path):
    """(nuisance, [cells]) of every table line of the vehicle's file; a line of the
    jointed-line part is marked so."""
    line_ref = False
    for line in path.read_text().splitlines():
        if line.startswith("On a jointed line"):
            line_ref = True
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if len(cells) != 6 or cells[0] == "nuisance" or cells[0].startswith("---"):
            continue
        yield (cells[0] + (" (line reference)" if line_ref else "")), cells[1:]


# The lines of a detector that has learned its speed error and gain mismatch on the
# healthy bogie before the dampers fail (`tools/in-service-study.sh`'s LEARNED and
# "failing at 100 s": the estimates count from 40 s on).
LEARNED = ("failing at 100 s", "failing at 150 s")


def summary(path):
    alarms, runs, right, fail, both, single, named, faulted = 0, 0, 0, 0, 0, 0, 0, 0
    where, worst, weak = [], (2.0, ""), []
    late = [0, 0, (2.0, "")]  # right, failures, worst line of the learned lines
    for name, (fa, nr, nb, sf, _) in rows(path):
        if c := count(fa):
            alarms += c[0]
            runs += c[1]
            if c[0]:
                where.append(f"{name} {c[0]}/{c[1]}")
        if (c := count(nr)) and name.startswith(LEARNED):
            late[0] += c[0]
            late[1] += c[1]
            if c[0] / c[1] < late[2][0]:
                late[2] = (c[0] / c[1], name)
        elif c:
            right += c[0]
            fail += c[1]
            if c[0] / c[1] < worst[0]:
                worst = (c[0] / c[1], name)
        if c := count(nb):
            both += c[0]
            single += c[1]
        if c := count(sf):
            named += c[0]
            faulted += c[1]
            if c[0] < c[1]:
                weak.append(name.replace("sensor ", "").replace("@12", ""))
    pct = lambda k, n: f"{100 * k / n:.1f} %" if n else "–"
    return (f"{alarms} of {runs}" + (f" ({'; '.join(where)})" if where else ""),
            f"{pct(right, fail)} (worst: {worst[1]}, {pct(worst[0], 1)})",
            f"{pct(late[0], late[1])} (worst: {late[2][1]}, {pct(late[2][0], 1)})" if late[1] else "–",
            pct(both, single),
            f"{pct(named, faulted)}" + (f" (below 100 %: {', '.join(weak)})" if weak else ""))


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/in-service")
    print("| vehicle (reference) | healthy runs: damper alarms | failures ≥ 50 %: right axle (fresh) "
          f"| the same, {' or '.join(LEARNED)} (learned) | single failures named \"both\" | sensor faults: right channel ≤ 3 s |")
    print("|---|---|---|---|---|---|")
    for v, title in VEHICLES:
        f = out / f"{v}.md"
        if f.exists():
            print(f"| {title} | " + " | ".join(summary(f)) + " |")


if __name__ == "__main__":
    main()
