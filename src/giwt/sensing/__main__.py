"""``python -m giwt.sensing``: run the sensing demo and the lidar benchmark on one map."""

from giwt.sensing.bench import benchmark_lidar
from giwt.sensing.demo import main

if __name__ == "__main__":
    out = main()
    print("demo scan: %d beams, %d hits" % (out["ranges"].size, (out["ranges"] < 1e9).sum()))
    from giwt.world import generate_scene

    for map_type in "ABC":
        print(map_type, benchmark_lidar(generate_scene(map_type, "I", 0)))
