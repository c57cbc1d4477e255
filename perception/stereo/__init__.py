"""A stereo sample → the observed 3-D skeleton graph, matched to a design [Topo23]_.

``sample`` reads and writes the sample contract (folder or multipart), ``tree`` builds the MST
skeleton tree, ``graph`` lifts it to 3-D and measures it, ``match`` matches it to a design and
judges it against a truth, ``overlay`` draws the result.
"""
