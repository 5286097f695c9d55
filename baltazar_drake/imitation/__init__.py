"""Imitation (§5.3, §5.5.2-5.5.3): finite MDPs and dynamic programming (`mdp`), task specs that
turn an affordance network into an MDP (`taskspec`, `specs/`), Bayesian inverse reinforcement
learning (`birl`), the interaction games (`games`) and the chapter's experiments
(`experiments`). Pure numpy; no pydrake."""
