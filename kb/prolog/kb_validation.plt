/*  Tests of kb_validation.pl: in GMP mode the verdict of an unvalidated
    learned model decides nothing in a rule body.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_validation).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_validation, [cleanup(set_gmp(false))]).

:- include('kb_testing.plt').

%  A step is done when its verification found true; s1's verdict comes
%  from the model "abc", s2's from no learned model.

steps :-
    fresh,
    tell("[has_type(tracebot:is_successful, owl:'DatatypeProperty'), has_type(tracebot:hasVerificationResult, owl:'DatatypeProperty'), has_type(tracebot:hasVerificationResult, owl:'FunctionalProperty')]"),
    load([ rule("Success:Step",
                triple(A, tracebot:is_successful, true^^xsd:boolean),
                [ has_type(A, tracebot:'Step'),
                  triple(A, tracebot:isVerifiedBy, V),
                  triple(V, tracebot:hasVerificationResult, true^^xsd:boolean) ]) ]),
    tell("[has_type(s1, tracebot:'Step'), triple(s1, tracebot:isVerifiedBy, v1), closed(triple(s1, tracebot:isVerifiedBy, _)), triple(v1, tracebot:hasVerificationResult, true), triple(v1, tracebot:modelDigest, \"abc\"), triple(v1, tracebot:trainedOn, \"simulated\")]"),
    tell("[has_type(s2, tracebot:'Step'), triple(s2, tracebot:isVerifiedBy, v2), closed(triple(s2, tracebot:isVerifiedBy, _)), triple(v2, tracebot:hasVerificationResult, true)]").

test(without_gmp_every_verdict_decides, [setup(set_gmp(false))]) :-
    steps,
    ask("is_successful(s1)", true),
    ask("is_successful(s2)", true).
test(in_gmp_an_unvalidated_model_decides_nothing, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    ask("is_successful(s1)", unknown),
    ask("is_successful(s2)", true),
    ask("triple(v1, tracebot:hasVerificationResult, true)", true).
test(an_open_question_finds_only_the_decided_step, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    values("triple(X, tracebot:is_successful, true)", 'X', Xs),
    assertion(Xs == [s2]),
    set_gmp(false),
    values("triple(X, tracebot:is_successful, true)", 'X', All),
    assertion(All == [s1, s2]).
test(the_explanation_names_the_model, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    explained("is_successful(s1)", unknown, Because),
    assertion(( member(Item, Because), get_dict(unvalidated_model, Item, "abc"),
                get_dict(reason, Item, _) )).
test(a_composite_step_names_the_model_too, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    load([ rule("Success:Pair",
                triple(A, tracebot:is_successful, true^^xsd:boolean),
                [ has_type(A, tracebot:'Pair'),
                  triple(A, tracebot:hasStep, S),
                  triple(S, tracebot:is_successful, true^^xsd:boolean) ]) ]),
    tell("[has_type(p1, tracebot:'Pair'), triple(p1, tracebot:hasStep, s1), closed(triple(p1, tracebot:hasStep, _))]"),
    explained("is_successful(p1)", unknown, Because),
    assertion(( member(Item, Because), get_dict(unvalidated_model, Item, "abc") )),
    ask_reply("is_successful(p1)", none, all, Reply),     % explain: "all"
    assertion(( member(All, Reply.explanation.because), get_dict(unvalidated_model, All, "abc") )).
test(a_validation_record_lets_it_decide, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    tell("[triple(m1, tracebot:modelDigest, \"abc\"), triple(m1, tracebot:validationStatus, \"validated\")]"),
    ask("is_successful(s1)", true).
test(another_status_is_not_validated, [setup(set_gmp(true)), cleanup(set_gmp(false))]) :-
    steps,
    tell("[triple(m1, tracebot:modelDigest, \"abc\"), triple(m1, tracebot:validationStatus, \"rejected\")]"),
    ask("is_successful(s1)", unknown).

:- end_tests(kb_validation).
