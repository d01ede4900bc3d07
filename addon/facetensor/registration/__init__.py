"""Registration: every raw scan onto the template's topology (plain Python over the native core).

- ``units``: a scan's length unit, given or detected (``units_of``);
- ``template``: the template with its landmarks and morphable model (``RegistrationTemplate``,
  ``ict_template``);
- ``scan_registration``: one scan, cleaned, posed, cropped, rigidly then non-rigidly
  registered (``register_scan``, ``RegistrationOptions``, ``Registration``);
- ``subject``: one person's scans with one identity and scale (``register_subject``);
- ``batch``: a data set in parallel over processes or a Dask cluster (``register_dataset``).
"""
from .scan_registration import Registration, RegistrationOptions, register_scan
from .subject import register_subject, subject_template
from .template import RegistrationTemplate, ict_template
from .units import units_of

__all__ = [
    "Registration",
    "RegistrationOptions",
    "RegistrationTemplate",
    "ict_template",
    "register_scan",
    "register_subject",
    "subject_template",
    "units_of",
]
