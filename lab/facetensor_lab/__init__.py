"""facetensor_lab: the measuring bench beside the add-on, never shipped in its zip.

- ``simulate``: the simulated BU-3DFE twin (SIMULATED from the ICT model, not real scans);
- ``scan_simulator``: SIMULATED raw scans with their ground-truth correspondence;
- ``evaluation``: held-out errors of the expression models, in mm.

It imports the add-on (``facetensor``); nothing in the add-on imports it. From a
checkout: ``PYTHONPATH=addon:lab``.
"""
