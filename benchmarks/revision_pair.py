"""Two revisions of the code on the same seeds: is a change that alters the last bits of single runs still the
same ensemble?

    git worktree add /tmp/ref REF_COMMIT            # the code before the change
    python benchmarks/revision_pair.py /tmp/ref . --point 2d-s0.12-mu0.5 --setting fast --runs 120 \\
        --json benchmarks/revision_pair_friction2d.json

Each source tree runs seeds 1..runs of one point and setting of ``friction_ensembles.py`` in a process of its
own (that tree's ``grainshear`` first on ``sys.path``, checked), one seed after another; the two ensembles are
then compared as ``friction_ensembles.compare`` does (KS, AD, pull of the means) and seed by seed (the seeds
are the same, so are the packings up to the last bits of the preparation). The JSON holds both trees' commits,
the comparison, and the CPU seconds of each side (``cpu_s_per_run`` in each summary: the change's speed on
whole runs, preparation included, at the machine's load of the time).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import friction_ensembles as fe

_CHILD = """
import json, sys
tree, point, setting, runs, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
sys.path[:0] = [tree, tree + "/benchmarks"]
import grainshear, friction_ensembles as fe
if not grainshear.__file__.startswith(tree):
    sys.exit("grainshear was imported from " + grainshear.__file__ + ", not from " + tree)
json.dump([fe.one_run((point, setting, s)) for s in range(1, runs + 1)], open(out, "w"))
"""


def tree_rows(tree: str, point: str, setting: str, runs: int) -> list:
    """Seeds 1..runs of (point, setting) run by the code of the source tree ``tree``."""
    tree = os.path.abspath(tree)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "rows.json")
        subprocess.run(
            [sys.executable, "-c", _CHILD, tree, point, setting, str(runs), out], check=True, cwd=tmp
        )
        with open(out) as fh:
            return json.load(fh)


def commit_of(tree: str) -> str:
    """The tree's HEAD commit, with "+changes" where its work tree differs from it."""
    head = subprocess.run(["git", "-C", tree, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", tree, "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True)  # fmt: skip
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def result(ref: list, alt: list, point: str, setting: str, commits: tuple[str, str]) -> dict:
    """The JSON's content for two trees' rows on the same seeds."""
    return {
        "point": point,
        "setting": setting,
        "runs": len(ref),
        "ref_commit": commits[0],
        "alt_commit": commits[1],
        "alpha": fe.ALPHA,
        "comparison": fe.compare(ref, alt, same_packings=True),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ref", help="source tree of the code before the change")
    ap.add_argument("alt", help="source tree of the code after it")
    ap.add_argument("--point", default="2d-s0.12-mu0.5", choices=list(fe.POINTS))
    ap.add_argument("--setting", default="fast", choices=list(fe.SETTINGS))
    ap.add_argument("--runs", type=int, default=120, help="seeds (default 120)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.runs < 10:
        ap.error(f"--runs must be at least 10 (the Wilcoxon test's minimum), got {args.runs}")
    rows = [tree_rows(t, args.point, args.setting, args.runs) for t in (args.ref, args.alt)]
    res = result(*rows, args.point, args.setting, (commit_of(args.ref), commit_of(args.alt)))
    c = res["comparison"]
    print(f"{args.point} {args.setting}, {args.runs} seeds: ref {res['ref_commit']}, alt {res['alt_commit']}")
    for side in ("ref", "alt"):
        s = c[side]
        print(f"  {side}: mean {s['mean']:.5g} +- {s['err']:.2g}, censored {s['censored_fraction']:.2f}, "
              f"{s['cpu_s_per_run']:.2f} CPU s a run")  # fmt: skip
    p = c["paired"]
    print(f"  KS p {c['ks_p']:.3g}, AD p {c['ad_p']:.3g}, pull {c['mean_pull']:+.2f}; paired: "
          f"{p['equal_to_1e-3']:.2f} equal to 1e-3, median rel. diff {p['median_rel_diff']:.2g}, "
          f"Wilcoxon p {p['wilcoxon_p']}; agrees: {c['agrees']}")  # fmt: skip
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
