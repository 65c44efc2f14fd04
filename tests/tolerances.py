"""Test tolerances used in more than one place, each with why it is that size. A tolerance used
once is named beside its test, with its reason there."""

# float64 evaluation of a closed form or an orthonormal transform: tens of roundings of 1.1e-16.
FLOAT64 = 1e-12

# One float32 value carried through float64 arithmetic (a constant world: its colour times
# sqrt(4 pi)); float32 keeps 2^-24 = 6e-8 relative, and a few roundings stay under 1e-6.
FLOAT32_VALUE = 1e-6

# The same projection of the same float32 pixels, run again by other code (another entry point,
# process or thread count): the summation order moves float32 partial sums by about 1e-6 relative,
# and coefficients near zero by about 1e-6 of the peak absolute.
SAME_SH = dict(rtol=1e-5, atol=1e-6)

# As SAME_SH for kept Haar terms: one resampling and one float64 transform, so the fine details
# near zero agree to 1e-7 absolute.
SAME_HAAR = dict(rtol=1e-5, atol=1e-7)

# A map through a float32 image (Blender's image buffer, an EXR): 2^-24 relative per value, plus
# float32 evaluation of the model at the pixel directions.
FLOAT32_IMAGE = dict(rtol=1e-5, atol=1e-5)
