"""The counts and ratios quoted in docs/TRADEOFF.md, from the sweeps' CSVs.

    python3 docs/tradeoff/summarize.py docs/tradeoff/{rope-bridge,cloth-flag,box-stack,sphere-pile}.csv
"""
import csv
import sys


def value(row, key):
    return float(row[key]) if row[key] not in ("", "NaN") else None


def median(values):
    values = sorted(values)
    return values[len(values) // 2] if values else float("nan")


for path in sys.argv[1:]:
    rows = list(csv.DictReader(open(path)))
    stable = [r for r in rows if r["status"] == "ok"]
    gs = [r for r in stable if r["solver"] == "gauss-seidel" and r["tolerance"] == "0"]
    print(f"== {path}: {len(rows)} settings, {len(rows) - len(stable)} unstable")
    # Equal sweeps per step, same tick rate: does the side with more substeps win?
    for metric in ("rms_error_m", "max_stretch", "max_penetration_m"):
        pairs = wins = 0
        for a in gs:
            for b in gs:
                sa, ia = int(a["substeps"]), int(a["iterations"])
                sb, ib = int(b["substeps"]), int(b["iterations"])
                va, vb = value(a, metric), value(b, metric)
                if a["hz"] == b["hz"] and sa * ia == sb * ib and sa > sb and va is not None and vb is not None:
                    pairs += 1
                    wins += va <= vb
        if pairs:
            print(f"  more substeps at equal sweeps, {metric}: {wins} of {pairs} pairs smaller or equal")
    # Jacobi against Gauss-Seidel at the same setting.
    by = {(r["hz"], r["substeps"], r["iterations"], r["solver"]): r for r in stable}
    cost, error, depth = [], [], []
    for r in stable:
        g = by.get((r["hz"], r["substeps"], r["iterations"], "gauss-seidel"))
        if r["solver"] == "jacobi" and g:
            cost.append(float(r["ms_per_simulated_s"]) / float(g["ms_per_simulated_s"]))
            if float(g["rms_error_m"]) > 0:
                error.append(float(r["rms_error_m"]) / float(g["rms_error_m"]))
            if value(g, "max_penetration_m") and value(r, "max_penetration_m") is not None:
                depth.append(value(r, "max_penetration_m") / value(g, "max_penetration_m"))
    if cost:
        print(f"  Jacobi / Gauss-Seidel: wall time median {median(cost):.2f} (min {min(cost):.2f}), "
              f"RMS error median {median(error):.2f}, penetration median {median(depth):.2f}, "
              f"over {len(cost)} settings")
    for key, limit, name in (("max_stretch", 0.01, "stretch <= 1%"), ("max_stretch", 0.05, "stretch <= 5%"),
                             ("max_penetration_m", 0.001, "penetration <= 1 mm"),
                             ("max_penetration_m", 0.01, "penetration <= 10 mm")):
        ok = [r for r in stable if value(r, key) is not None and value(r, key) <= limit]
        if ok:
            c = min(ok, key=lambda r: float(r["ms_per_simulated_s"]))
            print(f"  cheapest with {name}: {c['hz']}Hz {c['substeps']}x{c['iterations']} {c['solver']}, "
                  f"{float(c['ms_per_simulated_s']):.3f} ms per simulated s")
