"""Domains for infocontrol: environments to rank action sets on (the library knows none of them).

``domains.mediated`` is the reference paper's mediated-interaction world (pymunk);
``domains.classic`` builds families of action sets on Gymnasium's classic-control environments.
"""
