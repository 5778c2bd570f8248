"""Learned volume from the point cloud (the paper's future work), in torch on the CPU.

- ``dataset``: renders generated instances of every type (seeds apart from the suites'),
  perceives them as the benchmark does, and stores the clouds with their truth;
- ``features``: what a model sees of a cloud (centred, fixed size) and the hand features;
- ``models``: a PointNet over the cloud and a small MLP over hand features, both predicting
  the log volume; ``train``: seeded training and evaluation; ``checkpoint``: save, load and
  refuse; ``estimator``: the ``learned`` and ``learned-fused`` volume estimators.

``dataset`` and ``features`` need no torch; the rest import it when first used.
"""
