"""From one photo to a textured, animatable face on the ICT topology (issue 12).

``texture``: the photo baked into ICT's UV layout, mirror-filled, and the
OBJ + MTL + PNG output; ``lighting``: the spherical-harmonic illumination fit
that turns it into an albedo.  The camera and shape fit (``fit_photo``) live
beside them.
"""
