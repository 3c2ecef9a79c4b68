"""Write the stored traces of python/tests/golden/ (run once, on the code to freeze).

Usage: python scripts/make_golden_traces.py [--only-loss]
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "tests"))

from golden_cases import CASES, GOLDEN  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--only-loss", action="store_true",
                        help="rewrite only the cases with per-link loss")
    args = parser.parse_args()
    GOLDEN.mkdir(exist_ok=True)
    for name, (loss, make) in CASES.items():
        if args.only_loss and not loss:
            continue
        make().to_npz(GOLDEN / f"{name}.npz")
        print("wrote", name)


if __name__ == "__main__":
    main()
