#!/usr/bin/env python3
"""The view_norm table of scripts/view-norm.sh, from each setting's report/results.md.

    python3 scripts/cross_rig_table.py OUT SETTING...     (SETTING = VIEW_NORM:RIG, OUT/<view>-<rig>/)

Reads the "Cross-rig" table by its header names (so a column added later does not shift it) and
prints, per run (weak, then strong), one row per setting: MPJPE on the in-rig test split and on
every held-out rig with its ratio to the in-rig MPJPE, and the worst camera over the best on each
held-out rig.
"""
import sys

RIGS = ["dome (held out)", "studio4", "webcam", "rolled4"]


def cross_rig(path):
    """{rig: {column header: cell}} of results.md's Cross-rig table."""
    text = open(path).read().split("## Cross-rig", 1)[1]
    lines = [l for l in text.splitlines() if l.startswith("|")]
    header = [c.strip() for c in lines[0].strip().strip("|").split("|")]
    table = {}
    for l in lines[2:]:
        cells = [c.strip() for c in l.strip().strip("|").split("|")]
        table[cells[0]] = dict(zip(header, cells))
    return table


def number(cell):
    try:
        return float(cell)
    except ValueError:
        return None


def main():
    out, settings = sys.argv[1], sys.argv[2:]
    for run in ["Weakly-supervised", "Strongly-supervised"]:
        first = cross_rig(f"{out}/{settings[0].replace(':', '-')}/report/results.md")
        if f"{run} MPJPE" not in next(iter(first.values())):
            continue  # trained with --only
        print(f"\n{run}: MPJPE (mm) / x in-rig; worst / best camera\n")
        head = ["view_norm", "training rig", "in-rig test", "cameras"]
        for r in RIGS:
            head += [r, "x", "cameras"]
        print("| " + " | ".join(head) + " |")
        print("|---|---|" + "---:|" * (len(head) - 2))
        for s in settings:
            view, rig = s.split(":")
            t = cross_rig(f"{out}/{view}-{rig}/report/results.md")
            split = next(v for k, v in t.items() if k.startswith("test split"))
            row = [view, rig, split[f"{run} MPJPE"], split[f"{run} worst / best camera"]]
            base = number(split[f"{run} MPJPE"])
            for r in RIGS:
                cells = t.get(r)
                if cells is None:
                    row += ["-", "-", "-"]
                    continue
                e = number(cells[f"{run} MPJPE"])
                row += [cells[f"{run} MPJPE"], f"{e / base:.3f}" if e and base else "-", cells[f"{run} worst / best camera"]]
            print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
