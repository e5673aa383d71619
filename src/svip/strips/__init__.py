"""STRIPS planning with typed objects, negative preconditions and derived predicates (axioms,
stratified negation): the skeleton search of the TAMP planner. It imports neither svip.skills
nor svip.planning (both build on it).

- task: atoms, literals, action schemas, axioms, ground actions, PlanningTask, from_pddl.
- grounding: ground (relaxed reachability), axiom strata, PlanningTimeout.
- relaxation: the compiled task (fact ids, successors, axiom closure) and its heuristics.
- search: gbfs, A*, lazy A*, solve, plan, SearchResult, validate_plan.
"""
