"""Training the neutral -> happiness direction (PCA + mLDA): ours vs scikit-learn.

The demo's size: 80 full heads (40 subjects, neutral + happiness level 4), 80,157
coordinates. Peer: PCA(svd_solver='full') then LinearDiscriminantAnalysis(solver='eigen',
shrinkage='auto') on the PCA scores, the scikit-learn route to the same kind of
regularised discriminant. Issue 3 benchmarks the full 2,500-face case.
"""
import numpy as np
from common import ict_folder, median_time, report

from facetensor.data import facs
from facetensor.data.ict import load_ict
from facetensor.model.two_class import fit_two_class
from facetensor_lab.simulate import simulate

faces = simulate(load_ict(ict_folder()), n_subjects=40, expressions=["HA"], levels=(4,))
labels = np.where(faces.expression == facs.NEUTRAL, "neutral", "happiness")
X = faces.vertices.reshape(len(labels), -1)
ours = median_time(lambda: fit_two_class(faces.vertices, labels, ("neutral", "happiness")), repeat=5)
try:
    from sklearn.decomposition import PCA
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    def sklearn_fit():
        Y = PCA(svd_solver="full").fit_transform(X.astype(np.float64))
        LinearDiscriminantAnalysis(solver="eigen", shrinkage="auto").fit(Y, labels)

    peer = median_time(sklearn_fit, repeat=3)
except ImportError:
    peer = None
    print("scikit-learn not installed: `make bench` installs it")
report(f"two-class PCA + mLDA, {X.shape[0]} faces x {X.shape[1]} coordinates", ours, peer,
       "scikit-learn PCA + LDA(eigen, shrinkage)")
