"""Statistical models of faces in correspondence, and their files.

- ``two_class``: PCA + mLDA direction between two classes (``TwoClassModel``);
- ``discriminant``: multi-class PCA + mLDA (``DiscriminantModel``);
- ``asm``: the active shape model (``ShapeModel``);
- ``tensor``: HOSVD, pairwise directions, personalised synthesis (``TensorModel``);
- ``model_file``: the versioned .npz format they share.
"""

from ..errors import InputError


def load_model(path):
    """Load any facetensor model file, whatever its kind."""
    from . import asm, model_file, tensor, two_class

    kinds = {two_class.KIND: two_class.TwoClassModel, tensor.KIND: tensor.TensorModel, asm.KIND: asm.ShapeModel}
    kind = model_file.peek_kind(path)
    if kind not in kinds:
        raise InputError(f"{path}: unknown model kind {kind!r} (known: {', '.join(kinds)})", path=path)
    return kinds[kind].load(path)
