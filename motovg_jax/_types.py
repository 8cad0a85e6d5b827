"""Type aliases shared across the package (jaxtyping shapes)."""

from jaxtyping import Array, ArrayLike, Float

Scalar = Float[Array, ""]
ScalarLike = Float[ArrayLike, ""]
Point2 = Float[Array, "2"]  # (x, z) in metres, x forward, z up

__all__ = ["Array", "ArrayLike", "Float", "Scalar", "ScalarLike", "Point2"]
