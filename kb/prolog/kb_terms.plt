/*  Tests of kb_terms.pl: prefixed names and their expansion.
*/
:- use_module(library(plunit)).
:- use_module(kb_terms).

:- begin_tests(kb_terms).

test(a_prefixed_name_is_its_full_iri) :-
    expand_resource(rdf:type, IRI),
    assertion(IRI == 'http://www.w3.org/1999/02/22-rdf-syntax-ns#type').

%  iri/2 (kb_model) asks whether a bound term is a prefixed name's IRI:
%  a compound there (a class expression) is no IRI, not an error.

test(a_compound_is_not_a_prefixed_names_iri, [fail]) :-
    expand_resource(owl:equivalentClass, and([a, b])).
test(an_iri_other_than_the_expansion_is_not_it, [fail]) :-
    expand_resource(rdf:type, 'http://example.org/type').
test(an_unknown_prefix_is_an_existence_error, [throws(error(existence_error(prefix, nope), _))]) :-
    expand_resource(nope:x, _).
test(a_local_name_that_is_no_constant_is_a_type_error,
     [throws(error(type_error(local_name, f(x)), _))]) :-
    expand_resource(rdf:f(x), _).

test(a_query_term_is_expanded_throughout) :-
    expand_term_iris(f(rdf:type, ^^("s", xsd:string), holds(rdf:type(a, b)), [dul:'X'|T], 12, owl:'1', X),
                     E),
    assertion(E =@= f('http://www.w3.org/1999/02/22-rdf-syntax-ns#type', "s",
                      holds(a, 'http://www.w3.org/1999/02/22-rdf-syntax-ns#type', b),
                      ['http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#X'|T], 12,
                      'http://www.w3.org/2002/07/owl#1', X)),
    assertion(var(X)).
test(a_query_term_with_an_unknown_prefix_is_an_existence_error,
     [throws(error(existence_error(prefix, zz), _))]) :-
    expand_term_iris(triple(zz:a, p, _), _).

:- end_tests(kb_terms).
