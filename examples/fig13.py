"""Fig. 13 of the paper: the criterion C_W of gait 1 against the walking speed, with the
four-bar (crossed) knee (solid) and the revolute knee (dashed), drawn to ``fig13.png``.

    python examples/fig13.py            # 1.0 to 4.0 km/h every 0.2 km/h
    python examples/fig13.py --quick    # three speeds only

Needs the ``fbknee`` package and **matplotlib**, an optional dependency of this example
only (``pip install matplotlib``; not part of fbknee's requirements).
"""

import argparse

import numpy as np

import fbknee


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three speeds only")
    parser.add_argument("--output", default="fig13.png", help="image file (fig13.png)")
    parser.add_argument("--jobs", type=int, default=None, help="threads (all cores)")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = [1.6, 2.2, 2.8] if args.quick else np.round(np.arange(1.0, 4.01, 0.2), 12)
    rows = fbknee.sweep(
        gaits=(1,), knees=("crossed", "revolute"), speeds_kmh=speeds, jobs=args.jobs
    )
    fig, ax = plt.subplots(figsize=(6, 4))
    for knee, style, label in (
        ("crossed", "-", "four-bar knee"),
        ("revolute", "--", "revolute knee"),
    ):
        pts = [(r["speed_kmh"], r["criterion"]) for r in rows if r["knee"] == knee]
        v, c = np.array(pts).T
        ok = np.array([r["success"] for r in rows if r["knee"] == knee])
        ax.plot(v, c, style, color="k", label=label)
        ax.plot(v[~ok], c[~ok], "x", color="r")
        for r in rows:
            if r["knee"] == knee:
                print(f"{knee:9s} {r['speed_kmh']:4.1f} km/h  C_W = {r['criterion']:10.3f}"
                      f"  {r['status']}")
    ax.set_xlabel("walking speed (km/h)")
    ax.set_ylabel(r"$C_W$ ((N m)$^2$ s / m)")
    ax.set_title("Gait 1: criterion against speed")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.output, dpi=150)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
