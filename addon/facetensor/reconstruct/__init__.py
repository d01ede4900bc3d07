"""From one photo to a textured, animatable face on the ICT topology (issue 12): the landmark checks
and the shape fit (fit.py), what the fit reads from the image file (photo_header.py), the photo baked
into ICT's UV layout with the OBJ + MTL + PNG output (texture.py), and the spherical-harmonic
illumination fit that turns it into an albedo (lighting.py); pipeline.reconstruct_photo runs them
all for the command line and Blender's Face from Photo. marks.py holds the bpy-free half of
landmarks placed by hand on the photo in Blender (the image plane's map to pixels, the mean-face
start, the landmark writers)."""
from .fit import PhotoFit, PhotoFitOptions, PhotoModel, check_landmarks, fit_photo
from .photo_header import PhotoHeader, read_photo_header
from .pipeline import reconstruct_photo

__all__ = ["PhotoFit", "PhotoFitOptions", "PhotoModel", "check_landmarks", "fit_photo", "PhotoHeader",
           "read_photo_header", "reconstruct_photo"]
