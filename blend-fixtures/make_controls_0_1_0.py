"""Rebuild controls_0_1_0.blend: the artist head with controls made by facetensor 0.1.0,
whose families live only in their tooltips (no ``_facetensor_controls`` record), so tests
can prove that later versions still read them.

    git archive 1d2e044 addon | tar -x -C /tmp/facetensor-0.1.0   # the 0.1.0 sources
    cp addon/facetensor/_native*.so addon/facetensor/lib*.so* /tmp/facetensor-0.1.0/addon/facetensor/
    PYTHONPATH=/tmp/facetensor-0.1.0/addon blender -b --factory-startup \\
        --python blend-fixtures/make_controls_0_1_0.py

It adds an expression from a two-class model (``facetensor_happiness``), two expressions
and a transition from a tensor model (``facetensor_anger``, ``facetensor_fear``,
``facetensor_anger_to_fear``) and two ASM mode sliders (``facetensor_asm_mode_1``, ``_2``),
all fitted on the head's topology from small random data (seeded).
Made with the oldest supported Blender (3.4) so every supported version opens it.
"""
import os

import bpy
import numpy as np

import facetensor
from facetensor.blender import controls
from facetensor.blender.objects import base_coordinates
from facetensor.model.asm import fit_asm
from facetensor.model.tensor import fit_tensor
from facetensor.model.two_class import fit_two_class

HERE = os.path.dirname(os.path.abspath(__file__))
assert facetensor.__version__ == "0.1.0" and not hasattr(controls, "control_records"), "run facetensor 0.1.0"

bpy.ops.wm.open_mainfile(filepath=os.path.join(HERE, "artist_head.blend"), load_ui=False)
head = bpy.data.objects["ArtistHead"]
del head["facetensor_surprise"]  # the artist's look-alike has its own test
base = base_coordinates(head).astype(np.float64)
rng = np.random.default_rng(0)

faces = np.concatenate([base + 0.02 * rng.normal(size=(10,) + base.shape),
                        base + 0.3 * rng.normal(size=base.shape) + 0.02 * rng.normal(size=(10,) + base.shape)])
two_class = fit_two_class(faces.astype(np.float32), ["neutral"] * 10 + ["happiness"] * 10,
                          ("neutral", "happiness"), source="0.1.0 fixture")
controls.add_expression_control(head, two_class)

offsets = {e: rng.normal(size=base.shape) * 0.5 for e in ("anger", "fear", "sadness")}
faces, subjects, expressions, levels = [], [], [], []
for s in range(5):
    identity = 0.2 * rng.normal(size=base.shape)
    faces.append(base + identity)
    subjects.append(f"S{s}"), expressions.append("neutral"), levels.append(0)
    for e, offset in offsets.items():
        for level in (1, 2):
            faces.append(base + identity + level / 2 * offset + 0.02 * rng.normal(size=base.shape))
            subjects.append(f"S{s}"), expressions.append(e), levels.append(level)
tensor = fit_tensor(np.array(faces, np.float32), subjects, expressions, levels, neutral="neutral",
                    source="0.1.0 fixture")
controls.add_tensor_controls(head, tensor, expressions=["anger", "fear"], transitions="anger:fear")

modes = rng.normal(size=(3,) + base.shape)
faces = base + np.tensordot(rng.normal(size=(16, 3)) * [1.0, 0.5, 0.25], modes, axes=1)
controls.add_asm_controls(head, fit_asm(faces.astype(np.float32), energy=0.95, source="0.1.0 fixture"), modes=2)

head["facetensor_anger"] = 0.5
head["facetensor_asm_mode_1"] = -1.0
path = os.path.join(HERE, "controls_0_1_0.blend")
bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
print("wrote", path, os.path.getsize(path), "bytes")
