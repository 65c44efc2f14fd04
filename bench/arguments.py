"""The benchmarks' command line: where they write (--out, made if missing) and their own options."""
import argparse
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def parse(*options):
    """The parsed arguments: --out (bench/out by default, made) and `options`, each a flag and
    the keywords of argparse's add_argument."""
    p = argparse.ArgumentParser()
    p.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    for flag, keywords in options:
        p.add_argument(flag, **keywords)
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    return args
