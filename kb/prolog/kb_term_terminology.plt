/*  Tests of kb_term_terminology.pl: terminology questions, two-valued.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_term_terminology).

:- include('kb_testing.plt').

ontology :-
    fresh,
    tell("[triple(tracebot:'Grasp', rdfs:subClassOf, dul:'Action'), triple(dul:'Action', rdfs:subClassOf, dul:'Event'), has_type(tracebot:'Grasp', owl:'Class'), has_type(dul:'Action', owl:'Class'), triple(dul:'Event', owl:disjointWith, dul:'Object'), triple(tracebot:grips, rdfs:subPropertyOf, tracebot:touches), has_type(tracebot:touches, owl:'ObjectProperty'), has_type(tracebot:partOf, owl:'TransitiveProperty'), triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart), triple(c1, owl:sameAs, c2), has_type(g1, tracebot:'Grasp')]").

test(subclass_of_is_the_closure) :-
    ontology,
    ask("subclass_of(tracebot:'Grasp', dul:'Event')", true),
    values("subclass_of(tracebot:'Grasp', C)", 'C', Cs),
    maplist(iri, [dul:'Action', dul:'Event', tracebot:'Grasp'], Expected0),
    msort(Expected0, Expected),
    assertion(Cs == Expected).
test(terminology_is_two_valued) :-
    ontology,
    ask("subclass_of(dul:'Event', tracebot:'Grasp')", false),
    ask("is_class(nothing)", false),
    ask("\\+ is_class(nothing)", true).
test(is_a_works_for_classes_and_individuals) :-
    ontology,
    ask("is_a(g1, dul:'Event')", true),
    ask("is_a(tracebot:'Grasp', dul:'Action')", true),
    ask("is_a(g1, dul:'Object')", false).
test(disjointness_is_inherited) :-
    ontology,
    ask("disjoint_with(tracebot:'Grasp', dul:'Object')", true),
    ask("disjoint_with(dul:'Object', dul:'Action')", true),
    ask("disjoint_with(tracebot:'Grasp', dul:'Action')", false).
test(property_questions) :-
    ontology,
    ask("subproperty_of(tracebot:grips, tracebot:touches)", true),
    ask("is_object_property(tracebot:touches)", true),
    ask("is_transitive_property(tracebot:partOf)", true),
    ask("is_symmetric_property(tracebot:partOf)", false),
    ask("has_inverse_property(tracebot:hasPart, tracebot:partOf)", true),
    ask("is_property(tracebot:touches)", true),
    ask("is_property(tracebot:grips)", false).
test(individuals_and_resources) :-
    ontology,
    ask("is_individual(g1)", true),
    ask("is_individual(tracebot:'Busy')", false),
    ask("is_individual(tracebot:'Grasp')", false),     % typed owl:Class
    ask("is_individual(tracebot:touches)", false),     % typed owl:ObjectProperty
    values("is_individual(X)", 'X', Individuals),
    assertion(Individuals == [g1]),
    ask("same_as(c2, c1)", true),
    ask("is_resource(c1)", true).
test(explanation_says_entailed) :-
    ontology,
    explained("subclass_of(tracebot:'Grasp', dul:'Action')", true, _),
    explained("subclass_of(dul:'Action', tracebot:'Grasp')", false, Because),
    assertion(( member(Item, Because), get_dict(not_entailed, Item, _) )).
test(rules_and_definitions_are_terminology) :-
    ontology,
    load([ rule("R", triple(X, rdf:type, tracebot:'Busy'), [triple(X, tracebot:grips, _)]),
           definition(tracebot:'Gripped', some(tracebot:grips, owl:'Thing')) ]),
    ask("swrl_rule(\"R\", H, B)", true),
    ask("class_definition(tracebot:'Gripped', E)", true),
    ask("class_definition(tracebot:'Busy', E)", false).

:- end_tests(kb_term_terminology).
