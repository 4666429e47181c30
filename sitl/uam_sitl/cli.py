"""uam-sitl command line (placeholder until the mission runner lands)."""
import sys


def main(argv=None) -> int:
    print("uam-sitl: mission runner not built yet", file=sys.stderr)
    return 2
