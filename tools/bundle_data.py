#!/usr/bin/env python3
"""Copy the Grid2Op test environments bundled under data/ from an installed grid2op wheel.

The copy is exact: every file the wheel's RECORD lists for an environment (compiled
__pycache__ files excepted, they are not shipped) is copied and its sha256 checked.

    python3 -m pip install grid2op==1.12.6
    python3 tools/bundle_data.py            # writes data/<env>/
    python3 tools/bundle_data.py --check    # verifies data/ against the wheel, copies nothing
"""
import argparse
import base64
import hashlib
import importlib.metadata as md
import pathlib
import shutil
import sys

ENVS = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020", "l2rpn_neurips_2020_track1"]
GRID2OP_VERSION = "1.12.6"


def sha256_b64(path: pathlib.Path) -> str:
    digest = hashlib.sha256(path.read_bytes()).digest()
    return base64.urlsafe_b64encode(digest).rstrip(b"=").decode()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(pathlib.Path(__file__).resolve().parents[1] / "data"))
    parser.add_argument("--check", action="store_true", help="only compare data/ with the wheel")
    args = parser.parse_args()

    dist = md.distribution("grid2op")
    if dist.version != GRID2OP_VERSION:
        print(f"warning: grid2op {dist.version} installed, data/ was made from {GRID2OP_VERSION}", file=sys.stderr)
    out = pathlib.Path(args.out)
    problems = 0
    for env in ENVS:
        prefix = f"grid2op/data/{env}/"
        n = 0
        for f in dist.files:
            rel = str(f)
            if not rel.startswith(prefix) or "__pycache__" in rel:
                continue
            src = pathlib.Path(dist.locate_file(f))
            dst = out / env / rel[len(prefix):]
            expected = f.hash.value if f.hash else None
            if expected and sha256_b64(src) != expected:
                print(f"{src}: does not match the wheel's RECORD", file=sys.stderr)
                problems += 1
                continue
            if args.check:
                if not dst.exists() or (expected and sha256_b64(dst) != expected):
                    print(f"{dst}: missing or different from the wheel", file=sys.stderr)
                    problems += 1
            else:
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dst)
            n += 1
        print(f"{env}: {n} files {'checked' if args.check else 'copied'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
