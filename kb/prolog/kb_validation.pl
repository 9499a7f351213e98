/*  TraceKB: the validation status of learned models, in GMP mode.
*/
:- module(kb_validation,
          [ set_gmp/1,                % +Boolean
            gmp/0,
            unvalidated_verdict/3     % +Verification, +Ctx, -Digest
          ]).
:- use_module(kb_syntax).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_facts, [triple_true/5]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Validation status of learned models (issue 19)

A verdict of a learned model (a tactile detector) carries the model's
digest, `triple(V, tracebot:modelDigest, "hex")`, and its training data's
provenance (`tracebot:trainedOn`, `tracebot:trainingDataDigest`).  A
model is *validated* when a validation record names its digest:
`triple(M, tracebot:modelDigest, "hex")` and `triple(M,
tracebot:validationStatus, "validated")`, told by the service's signed
act `POST /models/{digest}/validation` (a signer re-authenticating), so
it is journaled and read as of any time like every fact.

In GMP mode (`tracekb serve --gmp`, set_gmp/1) the result of a
verification whose model is not validated decides nothing in a rule
body: kb_term_triple makes `hasVerificationResult` unknown there, with
the item `unvalidated(V, Digest)` saying why.  The fact stays stored and
readable: triple/3 and holds/3 outside rule bodies see it as told.
Outside GMP mode, and for verdicts without a model digest (the
analytical vision checks, pump readings), nothing changes.
*/

:- dynamic gmp_on/0.

%! set_gmp(+Boolean) is det.
%
%  Switch GMP mode on (`true`) or off (`false`) for the whole process.

set_gmp(true) :-
    retractall(gmp_on),
    assertz(gmp_on).
set_gmp(false) :-
    retractall(gmp_on).

%! gmp is semidet.
%
%  The process runs in GMP mode.

gmp :-
    gmp_on.

%! unvalidated_verdict(+V, +Ctx, -Digest) is semidet.
%
%  In GMP mode, V is the verdict of the model with Digest, and no
%  validation record in Ctx's view names Digest as validated.

unvalidated_verdict(V, C, Digest) :-
    gmp_on,
    atom(V),
    iri(tracebot:modelDigest, PD),
    once(triple_true(V, PD, Digest, C, _)),
    \+ validated(Digest, V, C).

validated(Digest, V, C) :-
    iri(tracebot:modelDigest, PD),
    iri(tracebot:validationStatus, PS),
    triple_true(M, PD, Digest, C, _),
    M \== V,
    triple_true(M, PS, Status, C, _),
    validated_status(Status),
    !.

validated_status(Status) :-
    (   Status = Text^^_ -> true ; Text = Status ),
    atom_string(Text, "validated").
