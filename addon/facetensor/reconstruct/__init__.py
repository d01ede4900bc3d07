"""From one photo to a face on the ICT topology (issue 12): the landmark checks and the shape fit
(fit.py), and what the fit reads from the image file (photo_header.py)."""
from .fit import PhotoFit, PhotoFitOptions, PhotoModel, check_landmarks, fit_photo
from .photo_header import PhotoHeader, read_photo_header

__all__ = ["PhotoFit", "PhotoFitOptions", "PhotoModel", "check_landmarks", "fit_photo", "PhotoHeader",
           "read_photo_header"]
