"""``python -m giwt.expert``: the expert demo (the benchmark is ``python -m giwt.bench astar``)."""

from giwt.expert.demo import main

if __name__ == "__main__":
    out = main()
    print(
        f"demo: key point {out['key_point']}, label {out['label']:+d}, path {out['length_m']:.3f} m"
    )
