"""sfs.unfold — from a planar-faced surface to flat parts.

``options`` (UnfoldOptions) → ``polymesh`` (topology and face frames) → ``patterns`` (disk
regions) → ``tuck`` (the tuck layout of one pattern) → ``layout`` (cutting until it lies
flat) → ``parts`` (parts, seams, holes, labels) → ``unfolding`` (``unfold``: the whole
step and its report) → ``files`` (parts.json, DXF, SVG, overview).
"""
