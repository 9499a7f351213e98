/*  TraceKB: the three-valued kb_call evaluator.
*/
:- module(kb_eval,
          [ eval/3,                   % +Goal, +Ctx, -Result
            check_goal/1,             % +Goal
            new_ctx/5,                % +View, +Now, +Scope, +Explain, -Ctx
            ctx_view/2,               % +Ctx, -View
            ctx_now/2,                % +Ctx, -Now
            exists_truth/4,           % +Goal, +Ctx, -Truth, -Support
            time_value/2,             % +Term, -Seconds
            unit_value/3,             % @Term, -Factor, -Value
            found/1,                  % +Ctx
            set_found/1,              % +Ctx
            check_resource/1,         % @Term
            same_value/2,             % +Value1, +Value2
            boolean_property/2,       % +Property, +Ctx
            memoised/1                % :Goal
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(ordsets)).
:- use_module(library(assoc)).
:- use_module(kb_terms).
:- use_module(kb_store).
:- use_module(kb_model).
:- use_module(kb_syntax).

%  iri(+Prefixed, -IRI) with a constant argument is expanded when this
%  file is compiled, so hot paths do not expand rdf:type at every call.

goal_expansion(iri(Prefixed, IRI), IRI = Full) :-
    ground(Prefixed),
    catch(iri(Prefixed, Full), _, fail).
goal_expansion(typed(X, Class0, V), stored(pos, X, Type, Class, _, _, _, V)) :-
    ground(Class0),
    catch(( iri(Class0, Class), iri(rdf:type, Type) ), _, fail).

/** <module> Three-valued evaluation of kb_call queries

eval(+Goal, +Ctx, -Result) enumerates results `r(Truth, Since-Until,
Support)` on backtracking, binding Goal's variables for each.  Truth is
`true`, `false` or `unknown` (QUERY_LANGUAGE.md section 5):

  - an atom yields its true instances, its refuted instances and, unless
    it is ground and decided, one residual result standing for every
    other candidate: `false` when a local closure excludes them,
    `unknown` otherwise;
  - a conjunction combines its parts with Kleene's strong logic;
  - the answer to a query is `true` when some result is true, `false`
    when every result is false and `unknown` otherwise.

Since-Until is the valid-time interval over which a true result holds.
Support lists what decided the result, for `explain`: facts, negative
facts, closures, missing atoms and built-in calls.

The context is `ctx(View, Now, Scope, Mode, Found, Explain)`: View selects beliefs
(`now` or a transaction time), Now is the valid-time present, Scope is
`cover(A, B)` (the fact must hold over all of [A,B]) or `any`, Mode is
`strict` or `tolerant` (inside the unknown branch of a conjunction an
instantiation error of a built-in is an unknown, not an error), and Found
is set once a true solution exists, so unknown branches can be pruned.

Only the predicates listed here are evaluated; everything is checked by
check_goal/1 before anything runs, and call/N re-checks at run time.
*/

%! new_ctx(+View, +Now, +Scope, +Explain, -Ctx) is det.
%
%  Explain is `true` when the caller reads the support of undecided
%  results; `false` saves collecting what rule bodies miss.

new_ctx(View, Now, Scope, Explain, ctx(View, Now, Scope, strict, found(false), Explain)).

ctx_view(ctx(View, _, _, _, _, _), View).
ctx_now(ctx(_, Now, _, _, _, _), Now).
ctx_scope(ctx(_, _, Scope, _, _, _), Scope).
explaining(ctx(_, _, _, _, _, true)).

with_scope(ctx(V, N, _, M, F, E), Scope, ctx(V, N, Scope, M, F, E)).
tolerant(ctx(V, N, S, _, F, E), ctx(V, N, S, tolerant, F, E)).
fresh(ctx(V, N, S, M, _, E), ctx(V, N, S, M, found(false), E)).
wanting_true(ctx(V, N, S, M, _, E), ctx(V, N, S, M, found(true), E)).

%! found(+Ctx) is semidet.
%! set_found(+Ctx) is det.

found(ctx(_, _, _, _, found(true), _)).
set_found(ctx(_, _, _, _, Cell, _)) :-
    nb_setarg(1, Cell, true).

universal(0.0-1.0Inf).

%! eval(+Goal, +Ctx, -Result) is nondet.

eval(G, _, _) :-
    var(G),
    !,
    instantiation_error(G).
eval((A, B), C, R) :-
    !,
    eval(A, C, RA),
    eval_and(RA, B, C, R).
eval([], _, r(true, I, [])) :-
    !,
    universal(I).
eval([G], C, R) :-
    !,
    eval(G, C, R).
eval([G|Gs], C, R) :-
    !,
    eval((G, Gs), C, R).
eval((Cond -> Then ; Else), C, R) :-
    !,
    eval_if(Cond, Then, Else, C, R).
eval((Cond -> Then), C, R) :-
    !,
    eval_if(Cond, Then, fail, C, R).
eval((A ; B), C, R) :-
    !,
    (   eval(A, C, R)
    ;   eval(B, C, R)
    ).
eval(\+ G, C, R) :-
    !,
    eval_not(G, C, R).
eval(not(G), C, R) :-
    !,
    eval_not(G, C, R).
eval(naf(G), C, r(T, I, [naf(G, T0)|S])) :-
    !,
    exists_truth(G, C, T0, S),
    universal(I),
    (   T0 == true
    ->  T = false
    ;   T = true
    ).
eval(once(G), C, R) :-
    !,
    eval_once(G, C, R).
eval(ignore(G), C, R) :-
    !,
    (   eval_once(G, C, R0),
        R0 = r(true, _, _)
    ->  R = R0
    ;   universal(I),
        R = r(true, I, [])
    ).
eval(limit(N, G), C, R) :-
    !,
    must_be(nonneg, N),
    fresh(C, C1),
    limit(N, (eval(G, C1, R), R = r(true, _, _))).
eval(findall(T, G, L), C, R) :-
    !,
    fresh(C, C1),
    findall(T, eval(G, C1, r(true, _, _)), L0),
    builtin_result(unify_with_occurs_check(L, L0), C, R).
eval(forall(Cond, Action), C, R) :-
    !,
    eval_not((Cond, \+ Action), C, R).
eval(call(G), C, R) :-
    !,
    check_goal(G),
    eval(G, C, R).
eval(G, C, R) :-
    compound(G),
    compound_name_arguments(G, call, [G0|Extra]),
    !,
    must_be(callable, G0),
    G0 =.. L0,
    append(L0, Extra, L1),
    G1 =.. L1,
    check_goal(G1),
    eval(G1, C, R).
eval(true, _, r(true, I, [])) :-
    !,
    universal(I).
eval(fail, _, r(false, I, [])) :-
    !,
    universal(I).
eval(false, _, r(false, I, [])) :-
    !,
    universal(I).
eval(G during Interval, C, R) :-
    !,
    eval_during(G, Interval, C, R).
eval(G since T, C, R) :-
    !,
    time_value(T, Since),
    ctx_now(C, Now),
    with_scope(C, cover(Since, Now), C1),
    eval(G, C1, R).
eval(G until T, C, R) :-
    !,
    time_value(T, Until),
    with_scope(C, cover(Until, Until), C1),
    eval(G, C1, R).
eval(G, C, R) :-
    kb_atom(G),
    !,
    eval_atom(G, C, R).
eval(G, C, R) :-
    safe_builtin(G),
    !,
    builtin_result(G, C, R).
eval(G, _, _) :-
    unknown_goal(G).

unknown_goal(M:G) :-
    callable(G),
    !,
    functor(G, Name, Arity),
    existence_error(procedure, M:Name/Arity).
unknown_goal(G) :-
    (   callable(G)
    ->  functor(G, Name, Arity),
        existence_error(procedure, Name/Arity)
    ;   type_error(callable, G)
    ).

%  Kleene conjunction.  A false first part decides; after an unknown one
%  the rest only matters if it is false, so it is asked once, as a closed
%  formula, and only while no true solution is known.

eval_and(r(false, I, S), _, _, r(false, I, S)) :- !.
eval_and(r(true, IA, SA), B, C, R) :-
    !,
    eval(B, C, RB),
    and_true(RB, IA, SA, R).
eval_and(r(unknown, _, SA), B, C, r(T, I, S)) :-
    \+ found(C),
    tolerant(C, C1),
    bounded_truth(B, C1, TB, SB),
    universal(I),
    (   TB == false
    ->  T = false, S = SB
    ;   TB == unknown
    ->  T = unknown, append(SA, SB, S)
    ;   T = unknown, S = SA
    ).

and_true(r(false, I, S), _, _, r(false, I, S)) :- !.
and_true(r(unknown, _, SB), _, _, r(unknown, I, SB)) :-
    !,
    universal(I).
and_true(r(true, IB, SB), IA, SA, R) :-
    append(SA, SB, S),
    (   intersect(IA, IB, I)
    ->  R = r(true, I, S)
    ;   universal(I),
        R = r(unknown, I, [disjoint_intervals(IA, IB)|S])
    ).

intersect(S1-U1, S2-U2, S-U) :-
    S is max(S1, S2),
    U is min(U1, U2),
    S =< U.

%  After an unknown part, proving the rest false is worth a bounded
%  effort only: giving up leaves the conjunction unknown, which is always
%  sound (a large ontology would otherwise make every unknown answer
%  search it).

bounded_truth(B, C, T, S) :-
    call_with_inference_limit(refuted_truth(B, C, T0, S0), 200000, Outcome),
    (   Outcome == inference_limit_exceeded
    ->  T = unknown, S = [gave_up(B)]
    ;   T = T0, S = S0
    ).

%! exists_truth(+Goal, +Ctx, -Truth, -Support) is det.
%
%  The truth of Goal as an existentially closed formula: true if some
%  result is true, false if all are, unknown otherwise.  Goal's
%  variables stay unbound.

exists_truth(G, C, T, S) :-
    truth_until(true, G, C, T, S).

%  refuted_truth(+Goal, +Ctx, -Truth, -Support): as exists_truth/4, but
%  only whether Goal is false matters, so the search stops at the first
%  result that is not.

refuted_truth(G, C, T, S) :-
    truth_until(not_false, G, C, T, S).

%  truth_until(+Stop, +Goal, +Ctx, -Truth, -Support): Goal's results
%  noted until one is `true` (Stop `true`) or not `false` (`not_false`).

truth_until(Stop, G, C0, T, S) :-
    fresh(C0, C),
    State = state(false, []),
    (   \+ \+ ( eval(G, C, R),
                note_result(R, State),
                stops(Stop, R) )
    ->  true
    ;   true
    ),
    arg(1, State, T),
    arg(2, State, S).

stops(true, r(true, _, _)).
stops(not_false, r(T, _, _)) :-
    T \== false.

note_result(r(true, _, S), State) :-
    !,
    nb_setarg(1, State, true),
    nb_setarg(2, State, S).
note_result(r(unknown, _, S), State) :-
    !,
    nb_setarg(1, State, unknown),
    arg(2, State, S0),
    append(S0, S, S1),
    nb_setarg(2, State, S1).
note_result(r(false, _, S), State) :-
    (   arg(1, State, false)
    ->  arg(2, State, S0),
        append(S0, S, S1),
        nb_setarg(2, State, S1)
    ;   true
    ).

eval_not(G, C, r(T, I, S)) :-
    exists_truth(G, C, T0, S),
    negate(T0, T),
    universal(I).

negate(true, false).
negate(false, true).
negate(unknown, unknown).

eval_once(G, C0, R) :-
    fresh(C0, C),
    State = state(false, []),
    (   eval(G, C, R0),
        note_result(R0, State),
        R0 = r(true, _, _)
    ->  R = R0
    ;   arg(1, State, T),
        arg(2, State, S),
        universal(I),
        R = r(T, I, S)
    ).

eval_if(Cond, Then, Else, C0, R) :-
    fresh(C0, C),
    State = state(false, []),
    (   eval(Cond, C, RC),
        note_result(RC, State),
        RC = r(true, _, SC)
    ->  eval(Then, C0, RT),
        prepend_support(SC, RT, R)
    ;   arg(1, State, false)
    ->  eval(Else, C0, R)
    ;   arg(2, State, S),
        universal(I),
        R = r(unknown, I, S)
    ).

prepend_support(S0, r(T, I, S), r(T, I, S1)) :-
    append(S0, S, S1).

%  Scopes

eval_during(G, Interval, C, R) :-
    interval_bounds(Interval, C, Since, Until),
    (   number(Since), number(Until)
    ->  with_scope(C, cover(Since, Until), C1),
        eval(G, C1, R)
    ;   with_scope(C, any, C1),
        eval(G, C1, R),
        bind_interval(R, Since, Until)
    ).

interval_bounds([S0, U0], _, S, U) :-
    !,
    optional_time(S0, S),
    optional_time(U0, U).
interval_bounds(Event, C, S, U) :-
    atom(Event),
    !,
    (   event_bounds(Event, C, S0, U0)
    ->  S = S0,
        (   var(U0) -> U = 1.0Inf ; U = U0 )
    ;   existence_error(event_interval, Event)
    ).
interval_bounds(Other, _, _, _) :-
    type_error(interval, Other).

optional_time(T, T) :-
    var(T),
    !.
optional_time(T0, T) :-
    time_value(T0, T).

bind_interval(r(true, S0-U0, _), S, U) :-
    !,
    bind_bound(S, S0, >=),
    bind_bound(U, U0, =<).
bind_interval(_, _, _).

bind_bound(V, Fact, _) :-
    var(V),
    !,
    V = Fact.
bind_bound(Given, Fact, >=) :- Given >= Fact.
bind_bound(Given, Fact, =<) :- Given =< Fact.

%! time_value(+Term, -Seconds) is det.
%
%  A time point: a number of Unix seconds or `inf`.

time_value(T, _) :-
    var(T),
    !,
    instantiation_error(T).
time_value(inf, 1.0Inf) :- !.
time_value(T, S) :-
    number(T),
    !,
    S is float(T).
time_value(T, S) :-
    literal_value(T, V),
    !,
    S is float(V).
time_value(T, _) :-
    type_error(time, T).

in_scope(Since, Until, cover(A, B)) :-
    !,
    Since =< A,
    Until >= B.
in_scope(_, _, any).

%  Atoms over stored facts

%! kb_atom(@Goal) is semidet.
%
%  True for the knowledge-base predicates evaluated three-valued.

kb_atom(triple(_, _, _)).
kb_atom(holds(_, _, _)).
kb_atom(has_type(_, _)).
kb_atom(new_iri(_)).
kb_atom(new_iri(_, _)).
kb_atom(occurs(_)).
kb_atom(event_interval(_, _, _)).
kb_atom(rdf_list(_, _)).
kb_atom(builtin(_, _)).
kb_atom(G) :- verification(G, _, _).
kb_atom(G) :- terminology_goal(G).
kb_atom(G) :- allen_relation(G).
kb_atom(G) :- model_head(G).

eval_atom(triple(S, P, O), C, R) :-
    !,
    eval_triple(S, P, O, C, R).
eval_atom(holds(S, P, O), C, R) :-
    compound(O),
    unit_value(O, Factor, V),
    !,
    eval_in_unit(S, P, Factor, V, C, R).
eval_atom(holds(S, P, O), C, R) :-
    !,
    eval_property(owl, S, P, O, C, R).
eval_atom(has_type(X, Class), C, R) :-
    compound(Class),
    !,
    eval_class(X, Class, C, R).
eval_atom(has_type(X, Class), C, R) :-
    !,
    iri(rdf:type, Type),
    eval_property(owl, X, Type, Class, C, R).
eval_atom(new_iri(X), C, R) :-
    !,
    eval_atom(new_iri(X, tracebot:'Entity'), C, R).
eval_atom(new_iri(X, Class0), _, r(true, I, [])) :-
    !,
    expand_term_iris(Class0, Class),
    new_iri_for(Class, X),
    universal(I).
eval_atom(occurs(E), C, R) :-
    !,
    eval_occurs(E, C, R).
eval_atom(event_interval(E, S, U), C, R) :-
    !,
    eval_event_interval(E, S, U, C, R).
eval_atom(builtin(Name, Args), C, R) :-
    !,
    (   swrl_builtin(Name, Args, Goal)
    ->  (   computing_builtin(Name), Args = [_|Inputs] -> true ; Inputs = Args ),
        builtin_result(bound_inputs(Inputs, Goal), C, R)
    ;   length(Args, N),
        existence_error(swrl_builtin, Name/N)
    ).
eval_atom(G, C, R) :-
    verification(G, Thing, Property0),
    !,
    iri(Property0, Property),
    xsd(boolean, Bool),
    eval_completed(Thing, Property, true^^Bool, C, R).
eval_atom(rdf_list(L, Xs), C, R) :-
    !,
    ctx_view(C, View),
    (   rdf_list_items(L, View, Xs0)
    ->  builtin_result(Xs = Xs0, C, R)
    ;   universal(I),
        R = r(unknown, I, [missing(rdf_list(L, Xs))])
    ).
eval_atom(G, C, R) :-
    terminology_goal(G),
    !,
    eval_terminology(G, C, R).
eval_atom(G, C, R) :-
    allen_relation(G),
    !,
    eval_allen(G, C, R).
eval_atom(G, C, R) :-
    model_definition(G, Body),
    eval(Body, C, R).

%  holds/3, has_type/2 and rule bodies add what OWL axioms entail (true
%  instances only): the OWL 2 RL property rules composed (sub-properties,
%  equivalent, inverse, symmetric and transitive properties, property
%  chains; property_closure/5), hasValue restrictions and owl:sameAs.
%  owl_entailed/5 yields entailed instances; those also stored are
%  filtered out by the caller.

owl_entailed(S, P, O, C, R) :-
    atom(P),
    ctx_view(C, View),
    owl_profile(P, View, Profile),
    Profile \== [],
    member(Axiom, Profile),
    axiom_entailed(Axiom, S, P, O, C, R).

axiom_entailed(same_as, S, P, O, C, R) :-
    same_as_entailed(S, P, O, C, R).
axiom_entailed(composed, S, P, O, C, R) :-
    composed_entailed(S, P, O, C, R).
axiom_entailed(has_values(Restrictions), S, _, O, C, r(true, I, [has_value(R, V)|Sup])) :-
    iri(rdf:type, Type),
    (   atom(S)
    ->  triple_true(S, Type, T, C, r(true, I, Sup)),
        atom(T),
        ctx_view(C, View),
        subclass_of(T, R, View),
        memberchk(R-_, Restrictions),
        member(R-V, Restrictions)
    ;   member(R-V, Restrictions),
        triple_true(S, Type, R, C, r(true, I, Sup))
    ),
    (   var(O) -> O = V ; same_value(O, V) ).

%  owl_profile(+P, +View, -Axioms): what OWL says about P that entails
%  more P-facts: the property rules when they add to its stored facts
%  (composing/2), hasValue restrictions on P (a member of
%  `P value V` has the P-value V), and sameAs when the store has any.
%  Most properties have none; the profile is cached for the view `now`
%  until the terminology changes, so an atom pays one lookup for it.

owl_profile(P, View, Profile) :-
    cached(P, profile, View, Profile, property_profile(P, View, Profile)).

property_profile(P, View, Profile) :-
    (   same_as_in_use(View) -> SameAs = [same_as] ; SameAs = [] ),
    (   iri(rdf:type, P)
    ->  Profile = SameAs
    ;   property_axioms(P, View, Axioms),
        append(Axioms, SameAs, Profile)
    ).

property_axioms(P, View, Profile) :-
    (   composing(P-(+), View) -> Composed = [composed] ; Composed = [] ),
    iri(owl:onProperty, On),
    iri(owl:hasValue, HasValue),
    findall(R-V, ( stored(pos, R, On, P, _, _, _, View),
                   stored(pos, R, HasValue, V, _, _, _, View),
                   restriction_in_use(R, View) ), Values0),
    (   Values0 == [] -> Values = [] ; sort(Values0, Pairs), Values = [has_values(Pairs)] ),
    append(Composed, Values, Profile).

%! cached(+Key, +Kind, +View, -Value, :Goal) is det.
%
%  Value as Goal computes it, Kind of what Key (a resource) is; for the
%  view `now` computed once per terminology generation.

:- dynamic owl_cache/4.               % Key, Kind, Generation, Value

cached(Key, Kind, now, Value, Goal) :-
    !,
    terminology_generation(G),
    (   owl_cache(Key, Kind, G, Value0)
    ->  Value = Value0
    ;   once(Goal),
        (   once(owl_cache(_, _, G0, _)), G0 \== G
        ->  retractall(owl_cache(_, _, _, _))
        ;   true
        ),
        assertz(owl_cache(Key, Kind, G, Value))
    ).
cached(_, _, _, _, Goal) :-
    once(Goal).

inverse_property(P, Q, View) :-
    iri(owl:inverseOf, Inv),
    (   stored(pos, P, Inv, Q, _, _, _, View)
    ;   stored(pos, Q, Inv, P, _, _, _, View)
    ),
    atom(Q).

%  The OWL 2 RL property rules, composed (prp-spo1, prp-spo2, prp-eqp1/2,
%  prp-inv1/2, prp-symp, prp-trp).  A signed property P-(+) stands for P,
%  P-(-) for its inverse.  The view of a signed property (property_view/3)
%  is every signed property whose facts are its facts by sub-property,
%  equivalence, inverse and symmetry alone; its facts are then the view's
%  stored facts, the facts of the view's members with rules of their own
%  (transitivity, chains), the transitive closure if it is transitive, and
%  its chains' paths (a chain read backwards is reversed and inverted).
%  Those definitions are mutually recursive (SOMA's chains end in
%  transitive super-properties of themselves), so a query evaluates them
%  to a fixpoint over the goals g(SignedP, X) it reaches (closure/4): each
%  round re-evaluates every goal against the answers of the last, and a
%  round that adds nothing ends it.  Goals and answers are finite sets,
%  so it ends, also on cycles.

composed_entailed(S, P, O, C, r(true, I, [owl_rl(P)|Sup])) :-
    (   atom(S)
    ->  property_closure(P-(+), S, C, O, Sup)
    ;   atom(O)
    ->  property_closure(P-(-), O, C, S, Sup)
    ;   var(S)
    ->  ctx_view(C, View),
        distinct(S, view_subject(P-(+), View, S)),
        property_closure(P-(+), S, C, O, Sup)
    ),
    support_interval(Sup, I).

%! property_closure(+SignedP, +X, +Ctx, ?Y, -Support) is nondet.
%
%  Y is related to X by SignedP under the property rules; Support is the
%  facts that entail it.

property_closure(SP, X, C, Y, Support) :-
    closure(g(SP, X), C, Answers),
    (   atom(Y)
    ->  get_assoc(Y, Answers, Support)
    ;   var(Y)
    ->  gen_assoc(Y, Answers, Support)
    ;   gen_assoc(Y1, Answers, Support),
        same_value(Y, Y1)
    ).

%  composing(+SignedP, +View): the property rules add to SignedP's stored
%  facts: its view has an inverse, or a member with rules.

composing(SP, View) :-
    property_rules(SP, View, rules(Members, Complex, Transitive, Chains)),
    (   memberchk(_-(-), Members) -> true
    ;   Complex \== [] -> true
    ;   Transitive == true -> true
    ;   Chains \== []
    ).

%  property_rules(+P-Sign, +View, -Rules): rules(Members, Complex,
%  Transitive, Chains), cached like owl_profile/3.

property_rules(SP, View, Rules) :-
    cached(SP, property_rules, View, Rules, signed_rules(SP, View, Rules)).

signed_rules(P-Sign, View, rules(Members, Complex, Transitive, Chains)) :-
    view_walk([P-Sign], [P-Sign], View, Members),
    (   typed(P, owl:'TransitiveProperty', View) -> Transitive = true ; Transitive = false ),
    % A member's chains are lifted into P's own (their paths are P-paths);
    % a transitive member needs a goal of its own, unless P is transitive
    % too: then P's closure over the view's facts contains it.
    (   Transitive == true
    ->  Complex = []
    ;   findall(Q-S, ( member(Q-S, Members), Q-S \== P-Sign,
                       typed(Q, owl:'TransitiveProperty', View) ), Complex)
    ),
    findall(Chain, ( member(Q-S, Members),
                     property_chain(Q, View, Chain0),
                     oriented_chain(S, Chain0, Chain) ), Chains0),
    sort(Chains0, Chains).

property_chain(P, View, Chain) :-
    iri(owl:propertyChainAxiom, Axiom),
    stored(pos, P, Axiom, List, _, _, _, View),
    rdf_list_items(List, View, Chain0),
    Chain0 \== [],
    maplist(atom, Chain0),
    findall(Q-(+), member(Q, Chain0), Chain).

oriented_chain(+, Chain, Chain).
oriented_chain(-, Chain0, Chain) :-
    reverse(Chain0, Chain1),
    maplist(flip_signed, Chain1, Chain).

flip_signed(P-S0, P-S) :- flip_sign(S0, S).

flip_sign(+, -).
flip_sign(-, +).

%  view_walk(+Frontier, +Seen, +View, -Members): the signed properties
%  reached from Frontier by view_step/3 (a visited set: ontologies have
%  inverse and sub-property cycles).

view_walk([], Seen, _, Seen) :- !.
view_walk(Frontier, Seen0, View, Seen) :-
    findall(N, ( member(F, Frontier), view_step(F, N, View) ), Ns0),
    sort(Ns0, Ns),
    ord_subtract(Ns, Seen0, New),
    ord_union(Seen0, New, Seen1),
    view_walk(New, Seen1, View, Seen).

view_step(Q-S, Q1-S, View) :-
    subproperty_of(Q1, Q, View),
    Q1 \== Q.
view_step(Q-S, Q1-S, View) :-
    iri(owl:equivalentProperty, Eq),
    (   stored(pos, Q, Eq, Q1, _, _, _, View)
    ;   stored(pos, Q1, Eq, Q, _, _, _, View)
    ),
    atom(Q1).
view_step(Q-S, Q1-S1, View) :-
    inverse_property(Q, Q1, View),
    flip_sign(S, S1).
view_step(Q-S, Q-S1, View) :-
    typed(Q, owl:'SymmetricProperty', View),
    flip_sign(S, S1).

%  view_subject(+SignedP, +View, -X): X may start a SignedP-path: it
%  starts a stored fact of a view member, or a chain of one.

view_subject(SP, View, X) :-
    view_subject(SP, View, [], X).

view_subject(SP, View, Seen, X) :-
    \+ memberchk(SP, Seen),
    property_rules(SP, View, rules(Members, _, _, Chains)),
    (   member(Q-S, Members),
        (   S == (+) -> stored(pos, X, Q, _, _, _, _, View) ; stored(pos, _, Q, X, _, _, _, View) ),
        atom(X)
    ;   member([First|_], Chains),
        view_subject(First, View, [SP|Seen], X)
    ).

%  closure(+Goal, +Ctx, -Answers): the answers to Goal (an assoc from Y
%  to a support), the fixpoint of rounds over a table from goals to
%  answers.

closure(Goal, C, Answers) :-
    empty_assoc(NoAnswers),
    list_to_assoc([Goal-NoAnswers], Table0),
    closure_rounds(Table0, C, Table),
    get_assoc(Goal, Table, Answers).

closure_rounds(Table0, C, Table) :-
    Needs = needs([]),
    assoc_to_list(Table0, Goals),
    foldl(closure_round(Table0, Needs, C), Goals, Table0-false, Table1-Changed0),
    arg(1, Needs, Needed0),
    sort(Needed0, Needed),
    empty_assoc(NoAnswers),
    foldl(add_goal(NoAnswers), Needed, Table1-Changed0, Table2-Changed),
    (   Changed == true
    ->  closure_rounds(Table2, C, Table)
    ;   Table = Table2
    ).

closure_round(Last, Needs, C, Goal-Old, Table0-Changed0, Table-Changed) :-
    findall(Y-Sup, goal_answer(Goal, Last, Needs, C, Y, Sup), Pairs),
    foldl(add_answer, Pairs, Old-Changed0, New-Changed),
    put_assoc(Goal, Table0, New, Table).

add_answer(Y-Sup, A0-Changed0, A-Changed) :-
    (   get_assoc(Y, A0, _)
    ->  A = A0, Changed = Changed0
    ;   put_assoc(Y, A0, Sup, A), Changed = true
    ).

add_goal(NoAnswers, Goal, Table0-Changed0, Table-Changed) :-
    (   get_assoc(Goal, Table0, _)
    ->  Table = Table0, Changed = Changed0
    ;   put_assoc(Goal, Table0, NoAnswers, Table), Changed = true
    ).

%  goal_answer(+Goal, +Table, +Needs, +Ctx, -Y, -Support): one answer to
%  Goal in a round; a sub-goal not in Table yet is added to Needs.

goal_answer(g(SP, X), Table, Needs, C, Y, Sup) :-
    ctx_view(C, View),
    property_rules(SP, View, rules(Members, Complex, Transitive, Chains)),
    (   view_fact(Members, X, C, Y, Sup)
    ;   member(Q, Complex),
        answer(g(Q, X), Table, Needs, Y, Sup)
    ;   Transitive == true,
        answer(g(SP, X), Table, Needs, Z, Sup1),
        atom(Z),
        answer(g(SP, Z), Table, Needs, Y, Sup2),
        append(Sup1, Sup2, Sup)
    ;   member(Chain, Chains),
        chain_path(Chain, X, Table, Needs, Y, Sup)
    ).

chain_path([], X, _, _, X, []).
chain_path([SP|Rest], X, Table, Needs, Y, Sup) :-
    atom(X),
    answer(g(SP, X), Table, Needs, Z, Sup1),
    chain_path(Rest, Z, Table, Needs, Y, Sup2),
    append(Sup1, Sup2, Sup).

answer(Goal, Table, Needs, Y, Sup) :-
    (   get_assoc(Goal, Table, Answers)
    ->  gen_assoc(Y, Answers, Sup)
    ;   arg(1, Needs, Needed),
        nb_setarg(1, Needs, [Goal|Needed]),
        fail
    ).

%  view_fact(+Members, +X, +Ctx, -Y, -Support): a stored fact of a view
%  member relating X to Y, read forwards or backwards, in scope.  A large
%  view (dul:associatedWith has most of DUL and SOMA) is matched against
%  X's facts, found by X's index; a small one is looked up per member.

view_fact(Members, X, C, Y, Sup) :-
    (   Members = [_, _, _, _, _|_]
    ->  member(S, [+, -]),
        view_fact(S, X, _, C, Y, Sup),
        Sup = [fact(_, Q, _, _, _, _)],
        ord_memberchk(Q-S, Members)
    ;   member(Q-S, Members),
        view_fact(S, X, Q, C, Y, Sup)
    ).

%  view_fact(+Sign, +X, ?Q, +Ctx, -Y, -Support): a stored Q-fact relating
%  X to Y, read forwards or backwards, in scope.

view_fact(+, X, Q, C, Y, [fact(X, Q, Y, Si, Un, TF)]) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    stored(pos, X, Q, Y, Si, Un, TF, View),
    atom(Q),
    in_scope(Si, Un, Scope).
view_fact(-, X, Q, C, Y, [fact(Y, Q, X, Si, Un, TF)]) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    stored(pos, Y, Q, X, Si, Un, TF, View),
    atom(Y), atom(Q),
    in_scope(Si, Un, Scope).

%  support_interval(+Support, -Interval): when all the facts hold.

support_interval(Support, Since-Until) :-
    foldl(fact_interval, Support, 0.0-1.0Inf, Since0-Until0),
    (   Since0 =< Until0 -> Since = Since0, Until = Until0 ; universal(Since-Until) ).

fact_interval(fact(_, _, _, Si, Un, _), S0-U0, S-U) :-
    !,
    S is max(S0, Si),
    U is min(U0, Un).
fact_interval(_, I, I).

%  owl:sameAs: a fact about an individual holds of every individual the
%  same as it (the symmetric, transitive closure of the sameAs facts).
%  The store rarely has sameAs facts at all (same_as_in_use/1, cached).

same_as_entailed(S, P, O, C, r(true, I, [same_as(S1, S), same_as(O1, O)|Sup])) :-
    ctx_view(C, View),
    iri(owl:sameAs, Same),
    (   P == Same
    ->  atom(S),
        aliases(S, View, Os),
        member(O, Os),
        O \== S,
        S1 = S, O1 = O,
        universal(I),
        Sup = []
    ;   aliases(S, View, Ss),
        aliases(O, View, Os),
        member(S1, Ss),
        member(O1, Os),
        \+ ( S1 == S, O1 == O ),
        triple_true(S1, P, O1, C, r(true, I, Sup))
    ).

same_as_in_use(View) :-
    cached(owl:sameAs, in_use, View, Bool, any_stored(owl:sameAs, View, Bool)),
    Bool == true.

%  any_stored(+P, +View, -Bool): whether some fact has property P.

any_stored(P0, View, Bool) :-
    iri(P0, P),
    (   once(stored(pos, _, P, _, _, _, _, View)) -> Bool = true ; Bool = false ).

%! aliases(@X, +View, -Xs) is det.
%
%  X and the individuals the same as it; [X] for anything but a resource.

aliases(X, View, Xs) :-
    atom(X),
    !,
    iri(owl:sameAs, Same),
    alias_walk([X], [X], Same, View, Xs).
aliases(X, _, [X]).

alias_walk([], Seen, _, _, Seen) :- !.
alias_walk(Frontier, Seen0, Same, View, Seen) :-
    findall(Y, ( member(X, Frontier),
                 (   stored(pos, X, Same, Y, _, _, _, View)
                 ;   stored(pos, Y, Same, X, _, _, _, View)
                 ),
                 atom(Y) ), Ys0),
    sort(Ys0, Ys),
    ord_subtract(Ys, Seen0, New),
    ord_union(Seen0, New, Seen1),
    alias_walk(New, Seen1, Same, View, Seen).

same_individual(A, B, View) :-
    atom(A), atom(B),
    same_as_in_use(View),
    aliases(A, View, As),
    memberchk(B, As).

%! unit_value(@Term, -Factor, -Value) is semidet.
%
%  Term is a quantity such as `cm(5)` or `m(X)`: Value in a unit that is
%  Factor times the SI base unit in which numbers are stored.

unit_value(Term, Factor, Value) :-
    compound(Term),
    compound_name_arguments(Term, Unit, [Value]),
    unit(Unit, Factor),
    (   var(Value) -> true ; literal_value(Value, _) ).

unit(m, 1).     unit(cm, 0.01).   unit(mm, 0.001).  unit(km, 1000).
unit(kg, 1).    unit(g, 0.001).   unit(mg, 0.000001).
unit(s, 1).     unit(ms, 0.001).  unit(min, 60).    unit(h, 3600).
unit(n, 1).     unit(l, 0.001).   unit(ml, 0.000001).

%  holds(S, P, cm(X)) reads a stored number (SI) in centimetres; with X
%  bound it compares by value.

eval_in_unit(S, P, Factor, V, C, R) :-
    nonvar(V),
    !,
    literal_value(V, N),
    SI is N * Factor,
    eval_property(owl, S, P, =(SI), C, R).
eval_in_unit(S, P, Factor, V, C, R) :-
    eval_property(owl, S, P, X, C, R),
    (   R = r(true, _, _)
    ->  literal_value(X, N),
        V is round(N / Factor * 1.0e9) / 1.0e9
    ;   true
    ).

%  Defined heads (QUERY_LANGUAGE.md section 6) are completed: true when a
%  told fact or a rule body says so, false when refuted or when every rule
%  body for the head is false, unknown otherwise.  The verification
%  predicates are defined; so is every head a rule file declares with
%  `defined(Name/Arity)`: a class (arity 1) or a property (arity 2).

verification(is_feasible(A), A, tracebot:is_feasible).
verification(is_successful(A), A, tracebot:is_successful).
verification(is_functional(E), E, tracebot:is_functional).

%  verification_property(?P): facts with the full IRIs (first-argument
%  indexed: every atom asks it).

term_expansion(verification_property_(Local), verification_property(IRI)) :-
    iri(tracebot:Local, IRI).

verification_property_(is_feasible).
verification_property_(is_successful).
verification_property_(is_functional).

%  completed_atom(+P, +O0, +Ctx, -O): triple(S, P, O0) is an atom of a
%  defined head, O0 normalised to O.  In rule bodies too, so
%  `is_successful(?s, true)` of a sub-step that is false makes its parent
%  false.

completed_atom(P, O0, C, O) :-
    (   iri(rdf:type, P)
    ->  atom(O0),
        defined_head(O0, 1),
        O = O0
    ;   verification_property(P)
    ->  normalise_object(P, O0, C, O),
        xsd(boolean, Bool),
        O == true^^Bool
    ;   ground(O0),
        defined_head(P, 2),
        normalise_object(P, O0, C, O)
    ),
    !.

eval_completed(S, P, O, C, r(T, I, Support)) :-
    universal(I),
    (   triple_true(S, P, O, C, r(true, _, Sup))
    ->  T = true, Support = Sup
    ;   opposite_boolean(O, O2),
        triple_true(S, P, O2, C, r(true, _, Sup))
    ->  T = false, Support = Sup
    ;   once(owl_entailed(S, P, O, C, r(true, _, Sup)))
    ->  T = true, Support = Sup
    ;   triple_false(owl, S, P, O, C, r(false, _, Sup))
    ->  T = false, Support = Sup
    ;   % Each rule is evaluated once: up to the first true body, else all of them.
        findall(Label-R, ( limit(50, derived(S, P, O, C, Label, R)),
                           ( R = r(true, _, _) -> ! ; true ) ),
                Results),
        (   last(Results, Label-r(true, _, Sup))
        ->  T = true, Support = [rule(Label)|Sup]
        ;   (   iri(rdf:type, P) -> Head = O ; Head = P ),
            completed(Results, Head, T, Support)
        )
    ).

opposite_boolean(O, O2) :-
    xsd(boolean, Bool),
    (   O == true^^Bool -> O2 = false^^Bool
    ;   O == false^^Bool -> O2 = true^^Bool
    ).

%  When no body is true, the rule results decide a defined head: false
%  if there are rules and every body is false, else unknown with what the
%  bodies miss.

completed(Results, P, false, [completed(P)|Support]) :-
    Results \== [],
    forall(member(_-r(T, _, _), Results), T == false),
    !,
    findall(rule(L, S), member(L-r(_, _, S), Results), Support).
completed(Results, P, unknown, [undecided(P)|Missing]) :-
    findall(Item, ( member(L-r(unknown, _, S), Results),
                    undecided_item(L, S, Item) ), Missing0),
    list_to_set(Missing0, Missing).

%  What an undecided body lacks: its missing atoms, or else the rule
%  itself (its gap lies in a nested defined head).

undecided_item(Label, Support, rule(Label, M)) :-
    member(M, Support),
    M = missing(_).
undecided_item(Label, Support, rule(Label)) :-
    \+ memberchk(missing(_), Support).

%  SWRL built-ins (swrlb:) as closed-world Prolog goals.

swrl_builtin(equal, [A, B], same_literal(A, B)).
swrl_builtin(notEqual, [A, B], \+ same_literal(A, B)).
swrl_builtin(lessThan, [A, B], numeric_compare(<, A, B)).
swrl_builtin(lessThanOrEqual, [A, B], numeric_compare(=<, A, B)).
swrl_builtin(greaterThan, [A, B], numeric_compare(>, A, B)).
swrl_builtin(greaterThanOrEqual, [A, B], numeric_compare(>=, A, B)).
swrl_builtin(add, [R, A, B], arith(R, A + B)).
swrl_builtin(subtract, [R, A, B], arith(R, A - B)).
swrl_builtin(multiply, [R, A, B], arith(R, A * B)).
swrl_builtin(divide, [R, A, B], arith(R, A / B)).
swrl_builtin(mod, [R, A, B], arith(R, A mod B)).
swrl_builtin(pow, [R, A, B], arith(R, A ** B)).
swrl_builtin(abs, [R, A], arith(R, abs(A))).
swrl_builtin(booleanNot, [R, A], boolean_not(R, A)).
swrl_builtin(stringConcat, [R|Parts], text_concat(Parts, R)).
swrl_builtin(stringLength, [N, S], text_length(S, N)).
swrl_builtin(upperCase, [R, S], text_case(upper, S, R)).
swrl_builtin(lowerCase, [R, S], text_case(lower, S, R)).
swrl_builtin(contains, [S, T], text_contains(S, T)).
swrl_builtin(startsWith, [S, T], text_starts(S, T)).
swrl_builtin(endsWith, [S, T], text_ends(S, T)).

%  Helpers the built-ins call; numbers compare by value, text by content.
%  An unbound input is an instantiation error, so that after an unknown
%  atom a built-in stays unknown instead of failing.

bound_inputs(Inputs, Goal) :-
    (   ground(Inputs) -> call(Goal) ; instantiation_error(Inputs) ).

same_literal(A, B) :- same_value(A, B), !.
same_literal(A, B) :- text_of(A, T), text_of(B, T).
numeric_compare(Op, A, B) :-
    literal_value(A, VA), literal_value(B, VB),
    Goal =.. [Op, VA, VB], call(Goal).
arith(R, Expression0) :-
    Expression0 =.. [Op|Args0],
    maplist(literal_value, Args0, Args),
    Expression =.. [Op|Args],
    V is Expression,
    (   var(R) -> R = V ; literal_value(R, RV), RV =:= V ).
boolean_not(R, A) :-
    xsd(boolean, T),
    (   A == true^^T -> R = false^^T ; A == false^^T -> R = true^^T ).
text_of(X, T) :- string(X), !, T = X.
text_of(X^^_, T) :- atomic(X), !, atom_string(X, T).
text_of(X, T) :- atom(X), atom_string(X, T).
text_concat(Parts, R) :- maplist(text_of, Parts, Ts), atomics_to_string(Ts, R).
text_length(S, N) :- text_of(S, T), string_length(T, N).
text_case(upper, S, R) :- text_of(S, T), string_upper(T, R).
text_case(lower, S, R) :- text_of(S, T), string_lower(T, R).
text_contains(S, T) :- text_of(S, A), text_of(T, B), sub_string(A, _, _, _, B), !.
text_starts(S, T) :- text_of(S, A), text_of(T, B), string_concat(B, _, A), !.
text_ends(S, T) :- text_of(S, A), text_of(T, B), string_concat(_, B, A), !.

%! new_iri_for(+Class, -IRI) is det.
%
%  A fresh IRI in Class's namespace, named after Class, as KnowRob's
%  new_iri/2 does.

new_iri_for(Class, X) :-
    (   nonvar(X)
    ->  must_be(atom, X)
    ;   iri_namespace(Class, NS, Local),
        repeat,
        random_suffix(Suffix),
        atomic_list_concat([NS, Local, '_', Suffix], X),
        \+ stored(pos, X, _, _, _, _, _, now),
        !
    ).

iri_namespace(Class, NS, Local) :-
    (   sub_atom(Class, B, 1, A, '#')
    ->  B1 is B + 1,
        sub_atom(Class, 0, B1, _, NS),
        sub_atom(Class, _, A, 0, Local)
    ;   NS = '', Local = Class
    ).

random_suffix(Suffix) :-
    length(Codes, 10),
    maplist(random_char, Codes),
    atom_codes(Suffix, Codes).

random_char(C) :-
    random_between(0, 61, N),
    nth0(N, `ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789`, C).

%  triple/3: stored facts plus sub-properties and rdf:type through
%  sub-classes (level `rdfs`); holds/3, has_type/2 and rule bodies add OWL
%  entailment (level `owl`).  Both add rule heads.  A decided ground atom
%  yields no residual.

eval_triple(S, P, O, C, R) :-
    eval_property(rdfs, S, P, O, C, R).

eval_property(_, S, Wrapper, O, C, R) :-
    nonvar(Wrapper),
    property_wrapper(Wrapper),
    !,
    eval_wrapped(Wrapper, S, O, C, R).
eval_property(_, S, P, O0, C, R) :-
    atom(P), nonvar(S),
    completed_atom(P, O0, C, O),
    !,
    check_resource(S),
    (   atom(S)
    ->  remembered(completed-S-P-O, C, R1^eval_completed(S, P, O, C, R1), R)
    ;   eval_completed(S, P, O, C, R)
    ).
eval_property(L, S, P, O0, C, R) :-
    check_resource(S),
    check_resource(P),
    normalise_object(P, O0, C, O),
    (   ground(S-P-O)
    ->  (   derivable(P, O, C)
        ->  remembered(L-S-P-O, C, R1^ground_property(L, S, P, O, O0, C, R1), R)
        ;   ground_property(L, S, P, O, O0, C, R)
        )
    ;   (   triple_true(S, P, O, C, R)
        ;   derived_true(S, P, O, C, R)
        ;   L == owl,
            owl_entailed(S, P, O, C, R),
            \+ triple_true(S, P, O, C, _)
        ;   \+ found(C),
            (   triple_false(L, S, P, O, C, R)
            ;   triple_residual(L, S, P, O0, C, R)
            )
        )
    ).

ground_property(L, S, P, O, O0, C, R) :-
    (   triple_true(S, P, O, C, R)
    *-> true
    ;   once(derived_true(S, P, O, C, R))
    ->  true
    ;   L == owl,
        once(owl_entailed(S, P, O, C, R))
    ->  true
    ;   triple_false(L, S, P, O, C, R)
    *-> true
    ;   triple_residual(L, S, P, O0, C, R)
    ).

%  known_true(+S, +P, +O, +Ctx): a stored or entailed fact, rules aside.
%  A closure never refutes one, at either level: triple/3 not seeing an
%  entailed fact leaves it unknown, not false.

known_true(S, P, O, C) :-
    triple_true(S, P, O, C, _),
    !.
known_true(S, P, O, C) :-
    once(owl_entailed(S, P, O, C, _)).

%  Only true derivations are wanted here, so the rule bodies are evaluated
%  as if a true solution were known already: an unknown part of a body
%  ends it instead of asking whether the rest is false.

derived_true(S, P, O, C, r(true, I, [rule(Label)|Support])) :-
    wanting_true(C, C1),
    derived(S, P, O, C1, Label, r(true, I, Support)).

%  Property wrappers, as in KnowRob: transitive(P) follows chains of P,
%  reflexive(P) adds S itself, include_parents(P) adds the super-classes
%  of each value.  They nest, each wrapping the relation inside it, so
%  `transitive(reflexive(P))` is P's reflexive-transitive closure.  They
%  yield true instances and an unknown residual.

property_wrapper(transitive(_)).
property_wrapper(reflexive(_)).
property_wrapper(include_parents(_)).

eval_wrapped(Wrapper, S, O, C, R) :-
    (   wrapped_true(Wrapper, S, O, C, R)
    ;   \+ found(C),
        universal(I),
        R = r(unknown, I, [missing(triple(S, Wrapper, O))])
    ).

%  wrapped_true(+Relation, ?S, ?O, +Ctx, -Result): S and O are related by
%  Relation, a property or a wrapper around one.

wrapped_true(P, S, O, C, R) :-
    (   var(P) ; \+ property_wrapper(P) ),
    !,
    check_resource(P),
    triple_true(S, P, O, C, R).
wrapped_true(transitive(W), S, O, C, r(true, I, Support)) :-
    (   nonvar(S)
    ->  chain(W, S, O, C, [S], Support)
    ;   distinct(S, ( wrapped_true(W, S, _, C, _) ; nonvar(O), S = O )),
        chain(W, S, O, C, [S], Support)
    ),
    universal(I).
wrapped_true(reflexive(W), S, O, C, R) :-
    (   ( nonvar(S) ; nonvar(O) ),
        S = O,
        universal(I),
        R = r(true, I, [reflexive(W, S)])
    ;   wrapped_true(W, S, O, C, R)
    ).
wrapped_true(include_parents(W), S, O, C, r(true, I, Sup)) :-
    wrapped_true(W, S, O1, C, r(true, I, Sup)),
    atom(O1),
    ctx_view(C, View),
    subclass_of(O1, O, View).

%  chain(+W, +S, ?O, +Ctx, +Seen, -Support): O is reached from S in one or
%  more W-steps; a step back to a resource already seen ends the walk.

chain(W, S, O, C, Seen, Support) :-
    wrapped_true(W, S, O1, C, r(true, _, Sup1)),
    atom(O1),
    (   O = O1,
        Support = Sup1
    ;   \+ memberchk(O1, Seen),
        chain(W, O1, O, C, [O1|Seen], Sup2),
        append(Sup1, Sup2, Support)
    ).

check_resource(X) :-
    (   var(X) -> true
    ;   atom(X) -> true
    ;   type_error(resource, X)
    ).

%  `true`/`false` in object position of a data property are booleans.

normalise_object(P, O, C, B^^T) :-
    atom(P),
    (O == true ; O == false),
    boolean_property(P, C),
    !,
    B = O,
    xsd(boolean, T).
normalise_object(_, O, _, O).

boolean_property(P, C) :-
    ctx_view(C, View),
    (   iri(rdfs:range, Range), xsd(boolean, Bool),
        stored(pos, P, Range, Bool, _, _, _, View)
    ->  true
    ;   iri(rdf:type, Type), iri(owl:'DatatypeProperty', DP),
        stored(pos, P, Type, DP, _, _, _, View)
    ).

triple_true(S, P, O, C, r(true, Si-Un, [fact(S, P1, O1, Si, Un, TF)])) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    lookup_property(P, P1, View),
    lookup_object(P1, O, O1, Test, View),
    stored(pos, S, P1, O1, Si, Un, TF, View),
    object_test(Test, O1),
    in_scope(Si, Un, Scope).

lookup_property(P, P, _) :-
    var(P),
    !.
lookup_property(P, P1, View) :-
    subproperty_of(P1, P, View).

%  lookup_object(+P, +O, -O1, -Test, +View): O1 is the stored object to
%  look up, Test what it must pass.  rdf:type with a known class also
%  matches instances of sub-classes; values compare by value.

lookup_object(_, O, O, true, _) :-
    var(O),
    !.
lookup_object(P, O, O1, true, View) :-
    atom(O),
    iri(rdf:type, P),
    !,
    subclass_of(O1, O, View).
lookup_object(_, O, _, Test, _) :-
    value_pattern(O, Test),
    !.
lookup_object(_, O, O, true, _).

%  Objects compared by value: numbers and numeric literals, and the
%  comparison terms =(V) <(V) =<(V) >(V) >=(V).

value_pattern(O, =:=(V)) :-
    literal_value(O, V),
    !.
value_pattern(Cmp, Test) :-
    compound(Cmp),
    compound_name_arguments(Cmp, Op, [V0]),
    comparison_op(Op, Test0),
    literal_value(V0, V),
    !,
    Test =.. [Test0, V].

comparison_op(=,  =:=).
comparison_op(<,  <).
comparison_op(=<, =<).
comparison_op(>,  >).
comparison_op(>=, >=).

object_test(true, _) :- !.
object_test(Test, O) :-
    literal_value(O, V),
    Test =.. [Op, Ref],
    Goal =.. [Op, V, Ref],
    call(Goal).

%  A ground atom is false when an explicit negative fact covers it (also
%  for a super-property or a super-class, and at level owl for an
%  inverse or symmetric property), when a closure of S and P leaves it
%  out, or when a functional property has another value.

triple_false(_, S, P, O, C, r(false, Si-Un, [negative_fact(S, P1, O1, Si, Un, TF)])) :-
    ctx_view(C, View),
    ( atom(S) -> has_negative(S, View) ; true ),
    ctx_scope(C, Scope),
    negated_property(P, P1, View),
    ( var(S), atom(P1) -> has_negative_property(P1, View) ; true ),
    negated_object(P1, O, O1, View),
    stored(neg, S, P1, O1, Si, Un, TF, View),
    in_scope(Si, Un, Scope).
triple_false(owl, S, P, O, C, r(false, Si-Un, [negative_fact(O, Q, S, Si, Un, TF)])) :-
    atom(P),
    \+ iri(rdf:type, P),
    ctx_view(C, View),
    ( atom(O) -> has_negative(O, View) ; true ),
    ctx_scope(C, Scope),
    subproperty_of(P, P1, View),
    (   inverse_property(P1, Q, View)
    ;   typed(P1, owl:'SymmetricProperty', View),
        Q = P1
    ),
    stored(neg, O, Q, S, Si, Un, TF, View),
    in_scope(Si, Un, Scope).
triple_false(_, S, P, O, C, r(false, I, [closure(S, P, Si, Un, TF)])) :-
    nonvar(S), nonvar(P), nonvar(O),
    closed_in_scope(S, P, C, Si, Un, TF),
    \+ known_true(S, P, O, C),
    !,
    universal(I).
triple_false(L, S, P, O, C, r(false, I, [functional(P)|Sup])) :-
    nonvar(S), nonvar(P), nonvar(O),
    functional_property(P, C),
    functional_value(L, S, P, O2, C, Sup),
    \+ same_value(O, O2),
    ctx_view(C, View),
    \+ same_individual(O, O2, View),
    !,
    universal(I).

%  A max-cardinality restriction S is told a member of (`about exactly 1
%  Object`) that S already has as many known values for as it allows, in
%  its class, refutes any other value known to be in that class.

triple_false(L, S, P, O, C, r(false, I, [max_cardinality(S, P, N), fact(S, Type, R, Si, Un, TF)])) :-
    atom(S), atom(P), nonvar(O),
    \+ iri(rdf:type, P),
    ctx_view(C, View),
    max_restrictions(P, View, Restrictions),
    Restrictions \== [],
    iri(rdf:type, Type),
    member(max(R, N, Class), Restrictions),
    triple_true(S, Type, R, C, r(true, _, [fact(_, _, _, Si, Un, TF)])),
    in_class(O, Class, C),
    findall(Y, ( functional_value(L, S, P, Y, C, _), in_class(Y, Class, C) ), Ys0),
    sort(Ys0, Ys),
    length(Ys, Known),
    Known >= N,
    \+ ( member(Y, Ys), ( same_value(O, Y) ; same_individual(O, Y, View) ) ),
    !,
    universal(I).

%  An equivalent-class definition is necessary as well as sufficient, so a
%  definition that is false for S refutes S's membership.

triple_false(_, S, P, O, C, r(false, I, [rule(definition(O))|Support])) :-
    nonvar(S), atom(O),
    iri(rdf:type, P),
    class_definition(O, Expression),
    nested(not(S-P-O), definition_result(S, O, Expression, C, r(false, _, Support))),
    !,
    universal(I).
triple_false(_, S, P, O, C, r(false, I, [disjoint(O, T), fact(S, P, T, Si, Un, TF)])) :-
    nonvar(S), atom(O),
    iri(rdf:type, P),
    ctx_view(C, View),
    disjoint_partners(O, View, Partners),
    Partners \== [],
    stored(pos, S, P, T, Si, Un, TF, View),
    T \== O,
    atom(T),
    disjoint_types(T, O, Partners, View),
    !,
    universal(I).

%  disjoint_types(+T, +O, +Partners, +View): a super-class of T is one of
%  O's disjoint partners.  Completing a defined head asks this for one
%  told type against every rule's class, so the answer is cached per
%  terminology generation.

disjoint_types(T, O, Partners, View) :-
    cached(T-O, disjoint_types, View, Disjoint,
           (   subclass_of(T, T1, View), memberchk(T1, Partners)
           ->  Disjoint = true
           ;   Disjoint = false
           )),
    Disjoint == true.

%  max_restrictions(+P, +View, -Restrictions): the restrictions
%  `max(R, N, Class)` that allow at most N P-values in Class (owl:Thing
%  when unqualified), cached like owl_profile/3.

max_restrictions(P, View, Restrictions) :-
    cached(P, max, View, Restrictions, property_max_restrictions(P, View, Restrictions)).

property_max_restrictions(P, View, Restrictions) :-
    iri(owl:onProperty, On),
    findall(max(R, N, Class),
            ( stored(pos, R, On, P, _, _, _, View),
              restriction_in_use(R, View),
              max_cardinality(R, N, Class, View) ),
            Restrictions0),
    sort(Restrictions0, Restrictions).

%  A restriction only entails something about the individuals typed with
%  it or with a sub-class of it; one that only occurs inside a class
%  definition (an owl:equivalentClass intersection) has none.

restriction_in_use(R, View) :-
    iri(rdf:type, Type),
    iri(rdfs:subClassOf, Sub),
    (   once(stored(pos, _, Type, R, _, _, _, View))
    ->  true
    ;   once(stored(pos, _, Sub, R, _, _, _, View))
    ).

max_cardinality(R, N, Class, View) :-
    member(cardinality(Key, Qualified),
           [ cardinality(owl:maxCardinality, false), cardinality(owl:cardinality, false),
             cardinality(owl:maxQualifiedCardinality, true), cardinality(owl:qualifiedCardinality, true)
           ]),
    iri(Key, K),
    stored(pos, R, K, N0, _, _, _, View),
    literal_value(N0, N),
    (   Qualified == false
    ->  iri(owl:'Thing', Class)
    ;   iri(owl:onClass, OnClass), iri(owl:onDataRange, OnRange),
        (   stored(pos, R, OnClass, Class, _, _, _, View)
        ->  true
        ;   stored(pos, R, OnRange, Class, _, _, _, View)
        )
    ).

%  in_class(+X, +Class, +Ctx): X is known to be in Class (a datatype for
%  a literal), so it counts toward a qualified cardinality.

in_class(_, Class, _) :-
    iri(owl:'Thing', Class),
    !.
in_class(X, Class, C) :-
    atom(X),
    !,
    iri(rdf:type, Type),
    triple_true(X, Type, Class, C, _),
    !.
in_class(X, Class, _) :-
    literal_datatype(X, Class).

literal_datatype(_^^Type, Type) :- !.
literal_datatype(X, Type) :- string(X), !, xsd(string, Type).
literal_datatype(X, Type) :- integer(X), !, xsd(integer, Type).
literal_datatype(X, Type) :- float(X), xsd(double, Type).

%  The values that make a functional property's other values false: the
%  stored ones and, at level owl, the entailed ones.

functional_value(_, S, P, O, C, [fact(S, P, O, Si, Un, TF)]) :-
    triple_true(S, P, O, C, r(true, Si-Un, [fact(_, _, _, _, _, TF)])).
functional_value(owl, S, P, O, C, Sup) :-
    owl_entailed(S, P, O, C, r(true, _, Sup)).

negated_property(P, P, _) :-
    var(P),
    !.
negated_property(P, Super, View) :-
    subproperty_of(P, Super, View).

negated_object(P, O, Super, View) :-
    atom(O),
    iri(rdf:type, P),
    !,
    subclass_of(O, Super, View).
negated_object(_, O, O, _).

closed_in_scope(S, P, C, Si, Un, TF) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    stored(closed, S, P, -, Si, Un, TF, View),
    in_scope(Si, Un, Scope),
    !.

functional_property(P, C) :-
    ctx_view(C, View),
    iri(rdf:type, Type),
    iri(owl:'FunctionalProperty', FP),
    stored(pos, P, Type, FP, _, _, _, View),
    !.

same_value(A, B) :-
    A == B,
    !.
same_value(A, B) :-
    literal_value(A, VA),
    literal_value(B, VB),
    VA =:= VB.

%  A closure makes the other candidates false, unless triple/3 leaves out
%  an entailed one.

triple_residual(L, S, P, O, C, R) :-
    universal(I),
    (   nonvar(S), nonvar(P),
        closed_in_scope(S, P, C, Si, Un, TF),
        \+ ( L == rdfs, owl_entailed(S, P, O, C, _) )
    ->  R = r(false, I, [closure(S, P, Si, Un, TF)])
    ;   rule_gaps(S, P, O, C, Gaps),
        R = r(unknown, I, [missing(triple(S, P, O))|Gaps])
    ).

%  Rules and class definitions, evaluated backward against the current
%  scope (QUERY_LANGUAGE.md section 6).  Rules for the sub-classes of a
%  class count for it; definitions only for the class itself, since
%  trying the definition of every sub-class would make each type question
%  walk the ontology.  A derived fact is true when a
%  rule body is; a body that is not decided explains an unknown head.
%  A derivation never re-enters an atom it is deriving and nests at most
%  eight deep, so recursive rules and cyclic definitions terminate.

derived(S, P, O, C, Label, R) :-
    atom(P),
    iri(rdf:type, P),
    atom(O),
    !,
    ctx_view(C, View),
    (   rule_classes(O, View, Classes),
        member(O1, Classes),
        rule_for(P, Label, S, O1, Body0, Rule),
        rule_result(Rule, Body0, S, P, O1, C, R)
    ;   nonvar(S),
        class_definition(O, Expression),
        Label = definition(O),
        nested(S-P-O, definition_result(S, O, Expression, C, R))
    ).
derived(S, P, O, C, Label, R) :-
    atom(P),
    rule_for(P, Label, S, O, Body0, Rule),
    rule_result(Rule, Body0, S, P, O, C, R).

%  derivable(+P, ?O, +Ctx): rules or a class definition may conclude
%  triple(_, P, O), as derived/6 looks for them; only such atoms are worth
%  remembering, or searching for what their rules miss.

derivable(P, O, C) :-
    atom(P),
    iri(rdf:type, P),
    atom(O),
    !,
    (   class_definition(O, _)
    ->  true
    ;   ctx_view(C, View),
        rule_classes(O, View, Classes),
        Classes \== []
    ).
derivable(P, _, _) :-
    atom(P),
    rule_for(P, _, _, _, _),
    !.

%  rule_classes(+Class, +View, -Classes): the classes at or below Class
%  that rule heads conclude, so a type question tries only their rules.
%  A head with a variable class concludes Class itself.

rule_classes(Class, View, Classes) :-
    cached(Class, rule_classes, View, Classes, rule_classes_below(Class, View, Classes)).

rule_classes_below(Class, View, Classes) :-
    iri(rdf:type, Type),
    findall(K, ( rule_for(Type, _, _, K0, _),
                 (   var(K0) -> K = Class
                 ;   atom(K0), subclass_of(K0, Class, View), K = K0
                 ) ),
            Ks),
    sort(Ks, Classes).

%  A definition decides both whether S is a member and whether it is not,
%  so it is evaluated three-valued once for both questions.

definition_result(S, Class, Expression, C0, R) :-
    fresh(C0, C),
    memo(definition(S, Class), C, R1^eval_class(S, Expression, C, R1), R).

rule_result(Rule, Body0, S, P, O, C, R) :-
    body_plan(Rule, S, O, Body0, Plan),
    plan_body(Plan, Body0, Body),
    (   found(C) -> C1 = C ; fresh(C, C1) ),
    nested(S-P-O, eval(Body, C1, R)),
    after_body_result(R, C1).

%  Once a body is unknown for some binding, only a true one can change
%  what the rule says, so the rest of the body's search looks for true
%  results only; an explanation wants every gap and searches on.

after_body_result(r(unknown, _, _), C) :-
    \+ explaining(C),
    !,
    set_found(C).
after_body_result(_, _).

%  body_plan(+Rule, +S, +O, +Body, -Plan): the order in which to evaluate
%  the rule's body goals (their positions), for the head arguments bound
%  as S and O are now; computed once per rule (Rule is its Id) and
%  binding pattern.

body_plan(Rule, S, O, Body, Plan) :-
    (   var(S) -> BS = s ; BS = 'S' ),
    (   var(O) -> BO = o ; BO = 'O' ),
    cached(Rule, plan(BS, BO), now, Plan, ordered_positions(Body, Plan)).

ordered_positions(Body, Plan) :-
    order_body(Body, [], Ordered),
    positions(Ordered, Body, [], Plan).

positions([], _, _, []).
positions([Goal|Goals], Body, Used, [I|Is]) :-
    nth1(I, Body, G),
    G == Goal,
    \+ memberchk(I, Used),
    !,
    positions(Goals, Body, [I|Used], Is).

%  plan_body(+Plan, +Body, -Goals): the goals in plan order, read with
%  OWL entailment as holds/3 reads them: a told `verifies(V, A)`
%  satisfies a body atom `isVerifiedBy(A, V)`.

plan_body(Plan, Body, Goals) :-
    maplist(planned_goal(Body), Plan, Goals).

planned_goal(Body, I, Goal) :-
    nth1(I, Body, G),
    entailing_goal(G, Goal).

entailing_goal(triple(S, P, O), holds(S, P, O)) :- !.
entailing_goal(G, G).

%  order_body(+Goals, +BoundVars, -Ordered): the goals whose subject (or
%  object) is known go first, so a body is walked from what the head
%  binds instead of enumerating every fact of its first atom.

order_body([], _, []) :- !.
order_body(Goals, Bound, [Best|Ordered]) :-
    foldl(better_goal(Bound), Goals, none-(-1), Best-_),
    selectchk(Best, Goals, Rest),
    term_variables(Best, Vars),
    append(Vars, Bound, Bound1),
    order_body(Rest, Bound1, Ordered).

better_goal(Bound, Goal, Best0-Score0, Best-Score) :-
    goal_score(Goal, Bound, Score1),
    (   Score1 > Score0 -> Best-Score = Goal-Score1 ; Best-Score = Best0-Score0 ).

goal_score(triple(S, _, O), Bound, Score) :- !,
    known(S, Bound, KS),
    known(O, Bound, KO),
    Score is 2 * KS + KO.
goal_score(has_type(X, Class), Bound, Score) :- !,
    known(X, Bound, KX),
    (   atom(Class) -> Score is 2 * KX ; Score is 2 * KX - 1 ).
goal_score(builtin(Name, Args), Bound, Score) :- !,
    (   computing_builtin(Name), Args = [_|Inputs] -> true ; Inputs = Args ),
    (   known(Inputs, Bound, 1) -> Score = 3 ; Score = -1 ).
goal_score(_, _, 0).

%  Built-ins whose first argument is their result.

computing_builtin(add).        computing_builtin(subtract).
computing_builtin(multiply).   computing_builtin(divide).
computing_builtin(mod).        computing_builtin(pow).
computing_builtin(abs).        computing_builtin(booleanNot).
computing_builtin(stringConcat). computing_builtin(stringLength).
computing_builtin(upperCase).  computing_builtin(lowerCase).

known(T, Bound, K) :-
    (   term_variables(T, Vs), forall(member(V, Vs), ( member(B, Bound), B == V )) -> K = 1 ; K = 0 ).

%  nested(+Atom, :Goal) runs Goal to derive Atom unless a variant of Atom
%  is being derived already (a cycle) or eight derivations are open.  A
%  refusal is counted: what was derived meanwhile is partial, and memo/4
%  does not keep it.

nested(Atom, Goal) :-
    (   nb_current(kb_deriving, Open0), is_list(Open0) -> true ; Open0 = [] ),
    (   length(Open0, Depth),
        Depth < 8,
        \+ ( member(Active, Open0), Active =@= Atom )
    ->  b_setval(kb_deriving, [Atom|Open0]),
        call(Goal)
    ;   flag(kb_cut_derivations, N, N + 1),
        fail
    ).

%  deriving: a derivation is open (nested/2).

deriving :-
    nb_current(kb_deriving, [_|_]).

%! memoised(:Goal) is nondet.
%
%  Runs Goal (an ask) remembering, until it ends, the results of the
%  ground atoms that rule bodies and class definitions evaluate: the same
%  atom recurs in many bodies, and a remembered result saves deriving it
%  again.  A result is remembered only if no derivation was cut short
%  (a cycle or the depth limit) while it was computed, since such a
%  result depends on the derivations open at the time.

:- meta_predicate memoised(0).

memoised(Goal) :-
    setup_call_cleanup(nb_setval(kb_memo, on), Goal, end_memo).

:- dynamic memo_/3.                   % Hash, Key, Results

%  kb_memo is `off` outside an ask, `on` in one, and `used` once the ask
%  remembered a result: most asks remember none and need no retractall.

end_memo :-
    (   nb_current(kb_memo, used)
    ->  retractall(memo_(_, _, _))
    ;   true
    ),
    nb_setval(kb_memo, off).

%  remembered(+Atom, +Ctx, +Template^Goal, -Result): the results of Goal,
%  as Template, for Atom in Ctx.  Atoms asked at the top of a query are
%  evaluated once each and not remembered.

remembered(Atom, C, Generator, R) :-
    deriving,
    !,
    memo(Atom, C, Generator, R).
remembered(_, _, R^Goal, R) :-
    call(Goal).

%  memo(+Item, +Ctx, +Template^Goal, -Result): Goal's results for Item in
%  Ctx, computed once per ask.  Template is unbound when Goal runs, so all
%  its results are remembered whatever Result the caller wants.

memo(Item, C, Template^Goal, R) :-
    nb_current(kb_memo, State),
    State \== off,
    !,
    C = ctx(View, _, Scope, Mode, found(Found), _),
    Key = k(Item, View, Scope, Mode, Found),
    term_hash(Key, Hash),
    (   memo_(Hash, Key, Results)
    ->  true
    ;   get_flag(kb_cut_derivations, Cuts),
        findall(Template, Goal, Results),
        (   get_flag(kb_cut_derivations, Cuts)
        ->  nb_setval(kb_memo, used),
            assertz(memo_(Hash, Key, Results))
        ;   true
        )
    ),
    member(R, Results).
memo(_, _, R^Goal, R) :-
    call(Goal).

%  Only the outermost residual collects what rule bodies miss, and only
%  for an explanation: doing it inside derivations would re-derive at
%  every level.

rule_gaps(S, P, O, C, Gaps) :-
    (   explaining(C),
        \+ deriving,
        derivable(P, O, C)
    ->  findall(rule(Label, Missing),
                limit(20, ( derived(S, P, O, C, Label, r(unknown, _, Support)),
                            member(Missing, Support),
                            Missing = missing(_) )),
                Gaps0),
        list_to_set(Gaps0, Gaps)
    ;   Gaps = []
    ).

%! eval_class(?X, +Expression, +Ctx, -Result) is nondet.
%
%  Membership of X in a class expression, three-valued.

eval_class(X, Class, C, R) :-
    atom(Class),
    !,
    iri(rdf:type, Type),
    eval_property(owl, X, Type, Class, C, R).
eval_class(X, and(Cs), C, R) :-
    !,
    maplist(type_goal(X), Cs, Goals),
    eval(Goals, C, R).
eval_class(X, or(Cs), C, R) :-
    !,
    member(Ci, Cs),
    eval(has_type(X, Ci), C, R).
eval_class(X, not(Class), C, R) :-
    !,
    eval(\+ has_type(X, Class), C, R).
eval_class(X, some(P, Class), C, R) :-
    !,
    eval((holds(X, P, Y), has_type(Y, Class)), C, R).
eval_class(X, value(P, V), C, R) :-
    !,
    eval(holds(X, P, V), C, R).
eval_class(X, only(P, Class), C, R) :-
    !,
    eval(forall(holds(X, P, Y), has_type(Y, Class)), C, R).
eval_class(X, Cardinality, C, r(T, I, Support)) :-
    cardinality(Cardinality, Min, Max, P, Class),
    !,
    universal(I),
    findall(Y, eval((holds(X, P, Y), has_type(Y, Class)), C, r(true, _, _)), Ys0),
    sort(Ys0, Ys),
    length(Ys, N),
    (   nonvar(X), closed_in_scope(X, P, C, _, _, _) -> Closed = true ; Closed = false ),
    cardinality_truth(N, Min, Max, Closed, T),
    Support = [cardinality(X, P, N)].
eval_class(_, Expression, _, _) :-
    domain_error(class_expression, Expression).

type_goal(X, Class, has_type(X, Class)).

cardinality(min(N, P, C), N, inf, P, C).
cardinality(max(N, P, C), 0, N, P, C).
cardinality(exactly(N, P, C), N, N, P, C).

cardinality_truth(N, _, Max, _, false) :- Max \== inf, N > Max, !.
cardinality_truth(N, Min, Max, _, true) :- N >= Min, Max == inf, !.
cardinality_truth(N, Min, Max, true, true) :- N >= Min, N =< Max, !.
cardinality_truth(N, Min, _, true, false) :- N < Min, !.
cardinality_truth(_, _, _, _, unknown).

%  Terminology is about entailment: two-valued.

terminology_goal(subclass_of(_, _)).
terminology_goal(subproperty_of(_, _)).
terminology_goal(is_a(_, _)).
terminology_goal(is_class(_)).
terminology_goal(is_individual(_)).
terminology_goal(is_resource(_)).
terminology_goal(is_property(_)).
terminology_goal(is_object_property(_)).
terminology_goal(is_data_property(_)).
terminology_goal(is_functional_property(_)).
terminology_goal(is_transitive_property(_)).
terminology_goal(is_symmetric_property(_)).
terminology_goal(has_inverse_property(_, _)).
terminology_goal(has_equivalent_class(_, _)).
terminology_goal(same_as(_, _)).
terminology_goal(disjoint_with(_, _)).
terminology_goal(swrl_rule(_, _, _)).
terminology_goal(class_definition(_, _)).

eval_terminology(G, C, R) :-
    ctx_view(C, View),
    universal(I),
    (   terminology(G, View)
    *-> R = r(true, I, [entailed(G)])
    ;   R = r(false, I, [not_entailed(G)])
    ).

terminology(subclass_of(A, B), V) :- subclass_of(A, B, V).
terminology(swrl_rule(L, H, B), _) :- swrl_rule(L, H, B).
terminology(class_definition(C, E), _) :- class_definition(C, E).
terminology(subproperty_of(A, B), V) :- subproperty_of(A, B, V).
terminology(is_a(X, C), V) :-
    (   nonvar(X), is_class_in(X, V)
    ->  subclass_of(X, C, V)
    ;   iri(rdf:type, T),
        stored(pos, X, T, C0, _, _, _, V),
        subclass_of(C0, C, V)
    ).
terminology(is_class(X), V) :- is_class_in(X, V).
terminology(is_individual(X), V) :-
    iri(rdf:type, T),
    distinct(X, ( stored(pos, X, T, C, _, _, _, V), \+ meta_class(C) )).
terminology(is_resource(X), V) :-
    distinct(X, ( stored(pos, X, _, _, _, _, _, V) ; stored(pos, _, _, X, _, _, _, V), atom(X) )).
terminology(is_property(X), V) :-
    distinct(X, ( property_class(K), typed(X, K, V) ; stored(pos, _, X, _, _, _, _, V) )).
terminology(is_object_property(X), V) :- typed(X, owl:'ObjectProperty', V).
terminology(is_data_property(X), V) :- typed(X, owl:'DatatypeProperty', V).
terminology(is_functional_property(X), V) :- typed(X, owl:'FunctionalProperty', V).
terminology(is_transitive_property(X), V) :- typed(X, owl:'TransitiveProperty', V).
terminology(is_symmetric_property(X), V) :- typed(X, owl:'SymmetricProperty', V).
terminology(has_inverse_property(P, Q), V) :-
    iri(owl:inverseOf, Inv),
    (   stored(pos, P, Inv, Q, _, _, _, V)
    ;   stored(pos, Q, Inv, P, _, _, _, V)
    ).
terminology(has_equivalent_class(A, B), V) :-
    iri(owl:equivalentClass, Eq),
    (   stored(pos, A, Eq, B, _, _, _, V)
    ;   stored(pos, B, Eq, A, _, _, _, V)
    ).
terminology(same_as(A, B), V) :-
    iri(owl:sameAs, Same),
    (   A = B, nonvar(A)
    ;   stored(pos, A, Same, B, _, _, _, V)
    ;   stored(pos, B, Same, A, _, _, _, V)
    ).
terminology(disjoint_with(A, B), V) :-
    (   nonvar(A)
    ->  disjoint_partners(A, V, Partners),
        (   nonvar(B)
        ->  subclass_of(B, B1, V),
            memberchk(B1, Partners),
            !
        ;   member(B1, Partners),
            subclass_of(B, B1, V)
        )
    ;   disjoint_pair(A1, B1, V),
        subclass_of(B, B1, V),
        subclass_of(A, A1, V)
    ).

%  disjoint_partners(+A, +View, -Bs): the classes told disjoint with A or
%  one of its super-classes (cached: type questions ask it often).

disjoint_partners(A, View, Partners) :-
    cached(A, disjoint, View, Partners, class_partners(A, View, Partners)).

class_partners(A, View, Partners) :-
    (   disjointness_in_use(View)
    ->  findall(B, ( subclass_of(A, A1, View), disjoint_pair(A1, B, View) ), Bs),
        sort(Bs, Partners)
    ;   Partners = []
    ).

%  Told disjointness: owl:disjointWith (either way round), a complement
%  (below), and the members of an owl:AllDisjointClasses or
%  owl:disjointUnionOf list, pairwise.

disjoint_pair(A, B, V) :-
    iri(owl:disjointWith, Dis),
    (   stored(pos, A, Dis, B, _, _, _, V)
    ;   stored(pos, B, Dis, A, _, _, _, V)
    ).
disjoint_pair(A, B, V) :-
    (   complement_pair(A, B, V)
    ;   complement_pair(B, A, V)
    ).
disjoint_pair(A, B, V) :-
    nonvar(A),
    !,
    iri(rdf:first, First),
    stored(pos, Cell, First, A, _, _, _, V),
    list_head(Cell, V, Head),
    disjoint_list(Head, V),
    rdf_list_items(Head, V, Members),
    member(B, Members),
    B \== A.
disjoint_pair(A, B, V) :-
    disjoint_list(Head, V),
    rdf_list_items(Head, V, Members),
    select(A, Members, Others),
    member(B, Others).

%  complement_pair(?A, ?B, +View): A is a sub-class of, or equivalent to,
%  the complement of B (`A ⊑ ¬B`, `A ≡ ¬B`, the equivalence told either
%  way round), so nothing is in both.  Disjointness being symmetric, a
%  known B refutes A as well (disjoint_pair/3 asks both ways).

complement_pair(A, B, V) :-
    iri(owl:complementOf, Comp),
    (   nonvar(A)
    ->  complement_parent(A, X, V),
        stored(pos, X, Comp, B, _, _, _, V)
    ;   stored(pos, X, Comp, B, _, _, _, V),
        complement_parent(A, X, V)
    ),
    atom(A),
    atom(B),
    A \== B.

complement_parent(A, X, V) :-
    iri(rdfs:subClassOf, Sub),
    iri(owl:equivalentClass, Eq),
    (   stored(pos, A, Sub, X, _, _, _, V)
    ;   stored(pos, A, Eq, X, _, _, _, V)
    ;   stored(pos, X, Eq, A, _, _, _, V)
    ).

disjoint_list(Head, V) :-
    iri(owl:members, Members),
    iri(owl:'AllDisjointClasses', All),
    iri(rdf:type, Type),
    stored(pos, X, Members, Head, _, _, _, V),
    stored(pos, X, Type, All, _, _, _, V).
disjoint_list(Head, V) :-
    iri(owl:disjointUnionOf, Union),
    stored(pos, _, Union, Head, _, _, _, V).

list_head(Cell, V, Head) :-
    iri(rdf:rest, Rest),
    (   stored(pos, Previous, Rest, Cell, _, _, _, V)
    ->  list_head(Previous, V, Head)
    ;   Head = Cell
    ).

%  Whether any disjointness is told at all: most stores have none, and
%  then types are not refuted by it.

disjointness_in_use(V) :-
    cached(owl:disjointWith, in_use, V, Bool, disjointness_told(V, Bool)),
    Bool == true.

disjointness_told(V, Bool) :-
    (   member(P, [owl:disjointWith, owl:complementOf, owl:members, owl:disjointUnionOf]),
        any_stored(P, V, true)
    ->  Bool = true
    ;   Bool = false
    ).

typed(X, Class0, V) :-
    iri(Class0, Class),
    iri(rdf:type, T),
    stored(pos, X, T, Class, _, _, _, V).

is_class_in(X, V) :-
    nonvar(X),
    !,
    (   meta_class(M), typed(X, M, V)
    ->  true
    ;   iri(rdfs:subClassOf, Sub),
        (   stored(pos, X, Sub, _, _, _, _, V)
        ;   stored(pos, _, Sub, X, _, _, _, V)
        )
    ->  true
    ).
is_class_in(X, V) :-
    distinct(X, ( meta_class(M), typed(X, M, V) )).

meta_class(owl:'Class').
meta_class(rdfs:'Class').

property_class(rdf:'Property').
property_class(owl:'ObjectProperty').
property_class(owl:'DatatypeProperty').
property_class(owl:'AnnotationProperty').

%  rdf_list(+Head, -Items): an RDF collection.

rdf_list_items(L, _, []) :-
    iri(rdf:nil, L),
    !.
rdf_list_items(L, View, [X|Xs]) :-
    atom(L),
    iri(rdf:first, First),
    iri(rdf:rest, Rest),
    stored(pos, L, First, X, _, _, _, View),
    !,
    stored(pos, L, Rest, Next, _, _, _, View),
    !,
    rdf_list_items(Next, View, Xs).

%  Events.  An event's interval is dul:hasTimeInterval with
%  soma:hasIntervalBegin/End, as in KnowRob.  A missing end means the
%  event is still going on.

event_bounds(E, C, Begin, End) :-
    ctx_view(C, View),
    iri(dul:hasTimeInterval, HasI),
    iri(soma:hasIntervalBegin, HasB),
    iri(soma:hasIntervalEnd, HasE),
    stored(pos, E, HasI, I, _, _, _, View),
    (   stored(pos, I, HasB, B0, _, _, _, View)
    ->  time_value(B0, Begin)
    ;   true
    ),
    (   stored(pos, I, HasE, E0, _, _, _, View)
    ->  time_value(E0, End)
    ;   true
    ),
    !.

eval_event_interval(E, S, U, C, R) :-
    iri(dul:hasTimeInterval, HasI),
    iri(soma:hasIntervalBegin, HasB),
    iri(soma:hasIntervalEnd, HasE),
    with_scope(C, any, C1),
    eval((triple(E, HasI, I), triple(I, HasB, S), triple(I, HasE, U)), C1, R).

eval_occurs(E, C, R) :-
    ctx_view(C, View),
    iri(dul:hasTimeInterval, HasI),
    (   var(E)
    ->  distinct(E, stored(pos, E, HasI, _, _, _, _, View))
    ;   true
    ),
    (   event_bounds(E, C, B, U0), number(B)
    ->  ( var(U0) -> U = 1.0Inf ; U = U0 ),
        ctx_scope(C, Scope),
        occurs_result(Scope, E, B, U, R)
    ;   universal(I),
        R = r(unknown, I, [missing(occurs(E))])
    ).

occurs_result(any, E, B, U, r(true, B-U, [event_interval(E, B, U)])) :- !.
occurs_result(cover(S, T), E, B, U, r(Truth, B-U, [event_interval(E, B, U)])) :-
    (   B =< T, U >= S
    ->  Truth = true
    ;   Truth = false
    ).

%  Allen relations over events or [Begin, End] intervals.

allen_relation(G) :-
    compound(G),
    compound_name_arity(G, Name, 2),
    allen(Name, _).

allen(interval_before,   before).
allen(interval_after,    after).
allen(interval_meets,    meets).
allen(interval_met_by,   met_by).
allen(interval_overlaps, overlaps).
allen(interval_overlapped_by, overlapped_by).
allen(interval_starts,   starts).
allen(interval_started_by, started_by).
allen(interval_during,   during).
allen(interval_contains, contains).
allen(interval_finishes, finishes).
allen(interval_finished_by, finished_by).
allen(interval_equals,   equals).

eval_allen(G, C, R) :-
    G =.. [Name, A, B],
    allen(Name, Rel),
    universal(I),
    (   allen_interval(A, C, IA),
        allen_interval(B, C, IB)
    ->  (   allen_holds(Rel, IA, IB)
        ->  R = r(true, I, [allen(Rel, IA, IB)])
        ;   R = r(false, I, [allen(Rel, IA, IB)])
        )
    ;   R = r(unknown, I, [missing(G)])
    ).

allen_holds(before, _-E1, B2-_) :- E1 < B2.
allen_holds(after, B1-_, _-E2) :- B1 > E2.
allen_holds(meets, _-E1, B2-_) :- E1 =:= B2.
allen_holds(met_by, B1-_, _-E2) :- B1 =:= E2.
allen_holds(overlaps, B1-E1, B2-E2) :- B1 < B2, E1 > B2, E1 < E2.
allen_holds(overlapped_by, I1, I2) :- allen_holds(overlaps, I2, I1).
allen_holds(starts, B1-E1, B2-E2) :- B1 =:= B2, E1 < E2.
allen_holds(started_by, I1, I2) :- allen_holds(starts, I2, I1).
allen_holds(during, B1-E1, B2-E2) :- B1 >= B2, E1 =< E2.
allen_holds(contains, I1, I2) :- allen_holds(during, I2, I1).
allen_holds(finishes, B1-E1, B2-E2) :- E1 =:= E2, B1 > B2.
allen_holds(finished_by, I1, I2) :- allen_holds(finishes, I2, I1).
allen_holds(equals, B1-E1, B2-E2) :- B1 =:= B2, E1 =:= E2.

allen_interval([B0, E0], _, B-E) :-
    !,
    time_value(B0, B),
    time_value(E0, E).
allen_interval(Event, C, B-E) :-
    atom(Event),
    event_bounds(Event, C, B, E),
    number(B),
    number(E).

%  Built-ins: closed-world, evaluated by Prolog itself.

builtin_result(G, C, R) :-
    universal(I),
    catch(( call_builtin(G)
          *-> R = r(true, I, [builtin(G)])
          ;   R = r(false, I, [builtin(G)])
          ),
          error(E, Ctx),
          builtin_error(E, Ctx, G, C, I, R)).

builtin_error(instantiation_error, _, G, ctx(_, _, _, tolerant, _, _), I,
              r(unknown, I, [missing(G)])) :-
    !.
builtin_error(E, Ctx, _, _, _, _) :-
    throw(error(E, Ctx)).

call_builtin(X = Y) :- !, unify_with_occurs_check(X, Y).
call_builtin(G) :- call(G).

%! safe_builtin(@Goal) is semidet.
%
%  The closed-world built-ins a query may call: comparison, arithmetic,
%  type checks, list and text predicates.  None of them reads or writes
%  files, runs goals given as arguments or changes the database.

safe_builtin(G) :-
    callable(G),
    functor(G, Name, Arity),
    safe_builtin(Name, Arity).

safe_builtin(=, 2).        safe_builtin(\=, 2).
safe_builtin(==, 2).       safe_builtin(\==, 2).
safe_builtin(@<, 2).       safe_builtin(@>, 2).
safe_builtin(@=<, 2).      safe_builtin(@>=, 2).
safe_builtin(compare, 3).  safe_builtin(is, 2).
safe_builtin(=:=, 2).      safe_builtin(=\=, 2).
safe_builtin(<, 2).        safe_builtin(>, 2).
safe_builtin(=<, 2).       safe_builtin(>=, 2).
safe_builtin(succ, 2).     safe_builtin(plus, 3).
safe_builtin(between, 3).
safe_builtin(var, 1).      safe_builtin(nonvar, 1).
safe_builtin(atom, 1).     safe_builtin(number, 1).
safe_builtin(integer, 1).  safe_builtin(float, 1).
safe_builtin(atomic, 1).   safe_builtin(compound, 1).
safe_builtin(callable, 1). safe_builtin(is_list, 1).
safe_builtin(string, 1).   safe_builtin(ground, 1).
safe_builtin(is_dict, 1).
safe_builtin(functor, 3).  safe_builtin(arg, 3).
safe_builtin(=.., 2).      safe_builtin(copy_term, 2).
safe_builtin(length, 2).   safe_builtin(member, 2).
safe_builtin(memberchk, 2). safe_builtin(append, 3).
safe_builtin(append, 2).   safe_builtin(nth0, 3).
safe_builtin(nth1, 3).     safe_builtin(last, 2).
safe_builtin(reverse, 2).  safe_builtin(msort, 2).
safe_builtin(sort, 2).     safe_builtin(sort, 4).
safe_builtin(keysort, 2).  safe_builtin(list_to_set, 2).
safe_builtin(sum_list, 2). safe_builtin(sumlist, 2).
safe_builtin(max_list, 2). safe_builtin(min_list, 2).
safe_builtin(max_member, 2). safe_builtin(min_member, 2).
safe_builtin(numlist, 3).  safe_builtin(subtract, 3).
safe_builtin(intersection, 3). safe_builtin(union, 3).
safe_builtin(delete, 3).
safe_builtin(select, 3).   safe_builtin(selectchk, 3).
safe_builtin(permutation, 2). safe_builtin(flatten, 2).
safe_builtin(pairs_keys_values, 3). safe_builtin(pairs_keys, 2).
safe_builtin(pairs_values, 2).
safe_builtin(atom_concat, 3). safe_builtin(atom_length, 2).
safe_builtin(atom_chars, 2).  safe_builtin(atom_codes, 2).
safe_builtin(atom_number, 2). safe_builtin(atom_string, 2).
safe_builtin(number_codes, 2). safe_builtin(number_string, 2).
safe_builtin(char_code, 2).   safe_builtin(sub_atom, 5).
safe_builtin(upcase_atom, 2). safe_builtin(downcase_atom, 2).
safe_builtin(atomic_list_concat, 2). safe_builtin(atomic_list_concat, 3).
safe_builtin(string_concat, 3). safe_builtin(string_length, 2).
safe_builtin(string_chars, 2).  safe_builtin(string_codes, 2).
safe_builtin(string_to_atom, 2). safe_builtin(sub_string, 5).
safe_builtin(split_string, 4).  safe_builtin(string_lower, 2).
safe_builtin(string_upper, 2).  safe_builtin(string_code, 3).

%! check_goal(+Goal) is det.
%
%  Raises an error for the first sub-goal of Goal that kb_call does not
%  evaluate.  Variables are allowed: call/1 checks them when bound.

check_goal(G) :-
    var(G),
    !.
check_goal(G) :-
    control(G, Subgoals),
    !,
    maplist(check_goal, Subgoals).
check_goal(G) :-
    (   kb_atom(G)
    ;   safe_builtin(G)
    ),
    !.
check_goal(G) :-
    unknown_goal(G).

control((A, B), [A, B]).
control((A ; B), [A, B]).
control((A -> B), [A, B]).
control(\+ A, [A]).
control(not(A), [A]).
control(naf(A), [A]).
control(once(A), [A]).
control(ignore(A), [A]).
control(limit(_, A), [A]).
control(findall(_, A, _), [A]).
control(forall(A, B), [A, B]).
control(call(A), [A]).
control(G, []) :-
    compound(G),
    compound_name_arguments(G, call, [_, _|_]).
control(true, []).
control(fail, []).
control(false, []).
control([], []).
control([G|Gs], [G|Gs]).
control(G during _, [G]).
control(G since _, [G]).
control(G until _, [G]).
