"""Run every benchmark (`make bench`); each prints its medians and ratios."""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
BLENDER = os.environ.get("BLENDER", "blender")

def script(name):
    return os.path.join(HERE, name)


runs = [
    [sys.executable, script("bench_obj_read.py")],
    [sys.executable, script("bench_two_class.py")],
    [sys.executable, script("bench_statistics.py")],  # BU-3DFE size, peers in their own processes: minutes
    [sys.executable, script("bench_landmark_transfer.py")],
    [sys.executable, script("bench_nearest_neighbours.py")],
    [sys.executable, script("bench_rigid_icp.py")],
    [sys.executable, script("bench_subject_registration.py")],  # five scans x 2 ways x 3: about a minute
    [sys.executable, script("bench_photo_fit.py")],  # needs eos-py (requirements-bench.txt)
    [sys.executable, script("bench_photo_texture.py")],  # eos extract_texture takes seconds a run
    [sys.executable, script("bench_nonrigid_icp.py")],  # trimesh's nricp_amberg runs twice: about 2 minutes
    [sys.executable, script("bench_shape_keys.py")],  # Blender as a module (bpy 5.0)
    [BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script("bench_shape_keys.py")],
    [sys.executable, script("bench_tensor_controls.py")],  # the add-on's own controls, bpy 5.0
    [BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script("bench_tensor_controls.py")],
    [BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script("bench_playback.py")],
    [sys.executable, script("bench_binding.py")],  # a bound 50k-vertex head, bpy 5.0 (scipy is the peer)
]
# A Blender binary's embedded Python finds its standard library through PATH: keep
# this (pip) Python's bin folder out of it, or Blender 3.4 loses its own numpy.
blender_env = dict(os.environ, PATH=os.pathsep.join(
    p for p in os.environ["PATH"].split(os.pathsep) if os.path.abspath(p) != os.path.dirname(sys.executable)))
failed = 0
for cmd in runs:
    print(f"== {' '.join(os.path.basename(c) for c in cmd)}", flush=True)
    env = os.environ if cmd[0] == sys.executable else blender_env
    out = subprocess.run(cmd, cwd=HERE, capture_output=True, text=True, env=env)
    words = ("ms", "fps", "mm", "MB", "modes", "Blender", "not", "ratio", "target")
    lines = [l for l in out.stdout.splitlines() if ":" in l and any(w in l for w in words)]
    print("\n".join(lines) or out.stdout[-2000:], flush=True)
    if out.returncode:
        failed += 1
        print(out.stderr[-3000:], file=sys.stderr)
sys.exit(1 if failed else 0)
