//! The object-shape method (eqs 2.4-2.5): six basic grasps interpolated by object dimensions.
