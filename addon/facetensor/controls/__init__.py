"""The controls layer, without Blender: what a control is before ``blender/`` writes it.

- ``families``: the control families (expression, transition, ASM mode, landmark, ARKit);
- ``naming``: ``facetensor_<name>`` properties and ``ft_<name>`` shape keys;
- ``specs``: ``ControlSpec``, ``control_from_displacement`` (any displacement), the
  specs of every model kind and the checks of a batch;
- ``records``: the machine-readable record of each control (family, shape key,
  range, source file and hash) stored on the object.
"""
from .families import ARKIT, ASM_MODE, EXPRESSION, FAMILIES, LANDMARK, TRANSITION, TRANSITION_STYLES
from .naming import PROPERTY_PREFIX, SHAPE_KEY_PREFIX, control_name, property_name, safe_name, shape_key_name
from .records import (
                      FORMAT_VERSION,
                      RECORD_PROPERTY,
                      ControlRecord,
                      ModelSource,
                      SourceShape,
                      TransferSource,
                      read_records,
)
from .specs import (
                      SLIDER_LIMIT,
                      ControlSpec,
                      asm_control_specs,
                      check_batch,
                      control_from_displacement,
                      landmark_transfer_spec,
                      level_positions,
                      model_source,
                      parse_pairs,
                      tensor_control_specs,
                      two_class_spec,
)

__all__ = [
    "ARKIT", "ASM_MODE", "EXPRESSION", "FAMILIES", "LANDMARK", "TRANSITION", "TRANSITION_STYLES",
    "PROPERTY_PREFIX", "SHAPE_KEY_PREFIX", "control_name", "property_name", "safe_name", "shape_key_name",
    "FORMAT_VERSION", "RECORD_PROPERTY", "ControlRecord", "ModelSource", "SourceShape", "TransferSource",
    "read_records", "SLIDER_LIMIT", "ControlSpec", "asm_control_specs", "check_batch",
    "control_from_displacement", "landmark_transfer_spec", "level_positions", "model_source", "parse_pairs",
    "tensor_control_specs", "two_class_spec",
]
