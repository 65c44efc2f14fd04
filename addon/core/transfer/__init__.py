"""Precomputed radiance transfer (Sloan, Kautz and Snyder 2002): per vertex, visibility times the
clamped cosine projected onto the lighting's basis, so that shadowed diffuse is one dot product.

    rays     the rays of a bake: cosine-distributed hemisphere directions per vertex, in chunks
    sh       SH transfer vectors from those rays' visibility, and the relight L . T
"""
