"""The built-in disparity estimators, one module each, registered on import by the estimator registry.

* ``flow`` - DIS optical flow along the centre row and column, median, guided
  refinement: the fast approach of the paper's ref. [5] (Chen, Alain &
  Smolic, IMVIP 2017).
* ``plane_sweep`` - a cost volume over all views with guided-filter
  aggregation, occlusion-aware view selection and sub-pixel winner-take-all.
"""
