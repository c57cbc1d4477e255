"""CVF-DLO §III-A, shared by the instance and scene pipelines [CVF-DLO]_.

``skeleton`` cuts a mask's skeleton into paths at its intersections; ``pairing`` pairs the path
ends meeting at each intersection (End Pairs).
"""
