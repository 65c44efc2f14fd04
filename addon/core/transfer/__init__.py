"""Precomputed radiance transfer (Sloan, Kautz and Snyder 2002; Ng, Ramamoorthi and Hanrahan
2003): per vertex, visibility times the clamped cosine projected onto the lighting's basis, so
that shadowed diffuse is one dot product.

    rays       the rays of a bake: cosine-distributed hemisphere directions per vertex, in chunks
    sh         SH transfer vectors from those rays' visibility, and the relight L . T
    haar       Haar transfer from visibility at cube texels, kept sparse, and its sparse relight
    reference  the dense truth at the vertices: the world as texel lights, a shadow ray each
    choose     the smallest model that meets a tolerance in shadow: SH bands, or SH against Haar
"""
