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

# EEVEE's emission equals the shader's value to 0.03 % (DESIGN.md): the median pixel stays under 0.05 %.
EEVEE_MEDIAN = 5e-4

# A preview render against its own model's numpy prediction, as relative RMS over the covered
# pixels: EEVEE's 0.03 %, the half-float Normal pass (0.1 % at worst on the sphere), and the
# bilinear lookup of a Haar or specular map between its texels (0.45 % at worst for forest, see
# haar_group.MAP_SIZE) stay under 0.5 %; a preview that lost its lighting is off by 40 % or more.
PREVIEW_RMS = 5e-3

# EEVEE's Specular output against numpy, relative RMS: the half-float Normal pass that the
# reflections are rebuilt from (twice as sensitive as the normal) and the maps' bilinear
# sampling on the GPU.
EEVEE_SPECULAR = 0.01

# One pixel of a diffuse preview against its model's exact irradiance, relative to the peak. The
# largest part is a Haar model's 128 x 128 map interpolated bilinearly, 0.45 % at worst for forest
# (haar_group.MAP_SIZE); SH is exact to EEVEE's 0.03 %. The wrong texel put whole faces 90 % off.
PREVIEW_PIXEL = 0.01
