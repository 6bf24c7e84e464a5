"""Words MTSA reserves: they cannot be action labels (ltsa/lts/SymbolTable.java)."""

KEYWORDS = frozenset("""
const property range if then else forall when set progress menu animation actions controls deterministic
minimal compose target import assert fluent exists rigid constraint ltl_property initially optimistic
pessimistic closure abstract restricts instances prechart mainchart eTS uTS distribution systemModel
outputFileName distributedAlphabets def foreach exploration environment model goal environment_actions
component condition controller gr rtc rtcAnalysis starenv plant controllerSpec safety buchi assumption
failure liveness controllable checkCompatibility permissive controlled_det nonblocking lazyness
non_transient reachability activityFluents test_latency exceptionHandling concurrencyFluents controlstack
tier mdp probabilistic updatingController oldController mapping oldGoal newGoal transition graphUpdate
initialState transitions heuristic monolithicDirector marking disturbances
""".split())
