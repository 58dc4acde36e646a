"""``python -m giwt.sensing``: the sensing demo (its benchmark: ``python -m giwt.bench lidar``)."""

from giwt.sensing.demo import main

if __name__ == "__main__":
    out = main()
    print("demo scan: %d beams, %d hits" % (out["ranges"].size, (out["ranges"] < 1e9).sum()))
