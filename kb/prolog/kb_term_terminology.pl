/*  TraceKB: terminology questions (subclass_of/2, is_class/1, ...).
*/
:- module(kb_term_terminology, []).
:- use_module(library(lists)).
:- use_module(library(solution_sequences)).
:- use_module(kb_store, [stored/8, swrl_rule/3, class_definition/2]).
:- use_module(kb_model, [iri/2, subclass_of/3, subproperty_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, universal/1]).
:- use_module(kb_facts, [typed/3]).
:- use_module(kb_owl, [disjoint_partners/3, disjoint_pair/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Terminology questions

The RDFS/OWL model predicates of QUERY_LANGUAGE.md section 2 that ask
about the terminology (`subclass_of/2`, `is_class/1`, `disjoint_with/2`,
`swrl_rule/3`, ...), as a term file.  Terminology is about entailment:
these are two-valued, true with `entailed(G)`, else false with
`not_entailed(G)`, in the view of the context and in every scope.
Disjointness is read as kb_owl.pl tells it, so disjoint_with/2 and the
refutation of types agree.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

%  terminology_goal(Head): a terminology question; each becomes the hook
%  clauses of its functor.

term_expansion(terminology_goal(G),
               [ kb_eval:term_goal(G, []),
                 (kb_eval:term_eval(G, C, R) :- eval_terminology(G, C, R))
               ]).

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
    distinct(X, ( stored(pos, X, T, C, _, _, _, V), \+ schema_type(C) )).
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

%  schema_type(+C): C (a full IRI) types classes, properties or other parts of an ontology, so
%  what it types is no individual.
schema_type(C) :- meta_class(M), iri(M, C), !.
schema_type(C) :- property_class(K), iri(K, C), !.
schema_type(C) :- schema_class(K), iri(K, C), !.

schema_class(owl:'TransitiveProperty').
schema_class(owl:'SymmetricProperty').
schema_class(owl:'AsymmetricProperty').
schema_class(owl:'FunctionalProperty').
schema_class(owl:'InverseFunctionalProperty').
schema_class(owl:'ReflexiveProperty').
schema_class(owl:'IrreflexiveProperty').
schema_class(owl:'Restriction').
schema_class(owl:'Ontology').
schema_class(owl:'AllDisjointClasses').
schema_class(owl:'AllDisjointProperties').
schema_class(owl:'AllDifferent').
schema_class(owl:'Axiom').
schema_class(owl:'NegativePropertyAssertion').
schema_class(rdfs:'Datatype').

property_class(rdf:'Property').
property_class(owl:'ObjectProperty').
property_class(owl:'DatatypeProperty').
property_class(owl:'AnnotationProperty').

