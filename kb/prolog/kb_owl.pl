/*  TraceKB: OWL entailment beyond the property rules.
*/
:- module(kb_owl,
          [ owl_entailed/5,           % ?S, ?P, ?O, +Ctx, -Result
            same_individual/3,        % +A, +B, +View
            max_restrictions/3,       % +P, +View, -Restrictions
            in_class/3,               % +X, +Class, +Ctx
            disjoint_partners/3,      % +Class, +View, -Partners
            disjoint_types/4,         % +T, +O, +Partners, +View
            disjoint_pair/3           % ?A, ?B, +View
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [literal_value/2, same_value/2, xsd/2]).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_model, [iri/2, subclass_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, universal/1]).
:- use_module(kb_facts, [triple_true/5, rdf_list_items/3]).
:- use_module(kb_memo, [cached/5]).
:- use_module(kb_owl_rl, [composed_entailed/5, composing/2]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> OWL entailment

What OWL axioms add to the stored facts, for holds/3, has_type/2 and rule
bodies (QUERY_LANGUAGE.md sections 2 and 5), and what they refute:

  - owl_entailed/5, the entailed true instances: the property rules
    (kb_owl_rl.pl), hasValue restrictions and owl:sameAs, chosen per
    property by its profile, which is cached per terminology generation
    (most properties have none, so an atom pays one lookup for it);
  - the axioms kb_refute.pl and the terminology questions read:
    max-cardinality restrictions, class membership for qualified
    cardinalities, and told disjointness (owl:disjointWith, complements,
    owl:AllDisjointClasses, owl:disjointUnionOf).

The fixpoint of the property rules has a module of its own; everything
here is a lookup over told axioms, each cached where type questions ask
it often.
*/

%! owl_entailed(?S, ?P, ?O, +Ctx, -Result) is nondet.
%
%  holds/3, has_type/2 and rule bodies add what OWL axioms entail (true
%  instances only): the OWL 2 RL property rules composed (sub-properties,
%  equivalent, inverse, symmetric and transitive properties, property
%  chains; kb_owl_rl.pl), hasValue restrictions and owl:sameAs.  Yields
%  entailed instances; those also stored are filtered out by the caller.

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

%! same_individual(+A, +B, +View) is semidet.
%
%  A and B are resources told the same (owl:sameAs, closed under symmetry
%  and transitivity).

same_individual(A, B, View) :-
    atom(A), atom(B),
    same_as_in_use(View),
    aliases(A, View, As),
    memberchk(B, As).

%! disjoint_types(+T, +O, +Partners, +View) is semidet.
%
%  A super-class of T is one of O's disjoint partners (disjoint_partners/3).
%  Completing a defined head asks this for one told type against every
%  rule's class, so the answer is cached per terminology generation.

disjoint_types(T, O, Partners, View) :-
    cached(T-O, disjoint_types, View, Disjoint,
           (   subclass_of(T, T1, View), memberchk(T1, Partners)
           ->  Disjoint = true
           ;   Disjoint = false
           )),
    Disjoint == true.

%! max_restrictions(+P, +View, -Restrictions) is det.
%
%  Restrictions are the restrictions `max(R, N, Class)` that allow at
%  most N P-values in Class (owl:Thing when unqualified), cached like
%  owl_profile/3.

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

%! in_class(+X, +Class, +Ctx) is semidet.
%
%  X is known to be in Class (a datatype for a literal), so it counts toward a qualified cardinality.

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

%! disjoint_partners(+Class, +View, -Partners) is det.
%
%  Partners are the classes told disjoint with Class or one of its
%  super-classes, sorted (cached: type questions ask it often).

disjoint_partners(A, View, Partners) :-
    cached(A, disjoint, View, Partners, class_partners(A, View, Partners)).

class_partners(A, View, Partners) :-
    (   disjointness_in_use(View)
    ->  findall(B, ( subclass_of(A, A1, View), disjoint_pair(A1, B, View) ), Bs),
        sort(Bs, Partners)
    ;   Partners = []
    ).

%! disjoint_pair(?A, ?B, +View) is nondet.
%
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

