/*  TraceKB: the OWL 2 RL property rules, composed.
*/
:- module(kb_owl_rl,
          [ composed_entailed/5,      % ?S, +P, ?O, +Ctx, -Result
            composing/2,              % +SignedP, +View
            inverse_property/3        % +P, -Q, +View
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(library(assoc)).
:- use_module(library(solution_sequences)).
:- use_module(kb_terms, [same_value/2]).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_model, [iri/2, subproperty_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_scope/2, universal/1]).
:- use_module(kb_scope, [in_scope/3]).
:- use_module(kb_facts, [typed/3, rdf_list_items/3]).
:- use_module(kb_memo, [cached/5]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> OWL 2 RL property rules

The property rules of OWL 2 RL (prp-spo1, prp-spo2, prp-eqp1/2,
prp-inv1/2, prp-symp, prp-trp) evaluated together, to a fixpoint, for one
subject or object at a time: what holds/3 adds to a property's stored
facts through sub-properties, equivalent, inverse, symmetric and
transitive properties and property chains.  It is the one part of OWL
entailment that needs a fixpoint of its own, and the largest, so it is
kept apart from the rest (kb_owl.pl), which asks composing/2 whether a
property needs it and composed_entailed/5 for its facts.

A signed property P-(+) stands for P, P-(-) for its inverse.  The view of a signed property (property_rules/3)
is every signed property whose facts are its facts by sub-property,
equivalence, inverse and symmetry alone; its facts are then the view's
stored facts, the facts of the view's members with rules of their own
(transitivity, chains), the transitive closure if it is transitive, and
its chains' paths (a chain read backwards is reversed and inverted).
Those definitions are mutually recursive (SOMA's chains end in
transitive super-properties of themselves), so a query evaluates them
to a fixpoint over the goals g(SignedP, X) it reaches (closure/3): each
round re-evaluates every goal against the answers of the last, and a
round that adds nothing ends it.  Goals and answers are finite sets,
so it ends, also on cycles.
*/

%! inverse_property(+P, -Q, +View) is nondet.
%
%  Q is told the owl:inverseOf P, either way round.

inverse_property(P, Q, View) :-
    iri(owl:inverseOf, Inv),
    (   stored(pos, P, Inv, Q, _, _, _, View)
    ;   stored(pos, Q, Inv, P, _, _, _, View)
    ),
    atom(Q).

%! composed_entailed(?S, +P, ?O, +Ctx, -Result) is nondet.
%
%  triple(S, P, O) follows from the property rules, supported by the
%  facts that entail it; S or O may be unbound, not both.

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

%! composing(+SignedP, +View) is semidet.
%
%  The property rules add to SignedP's stored facts: its view has an
%  inverse, or a member with rules.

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

