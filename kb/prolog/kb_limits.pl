/*  TraceKB: wall-clock limits for requests.
*/
:- module(kb_limits,
          [ call_with_deadline/2,     % +Seconds, :Goal
            stop_watchdog/0
          ]).
:- use_module(library(error)).

/** <module> Request time limits

call_with_time_limit/2 of library(time) costs about 11 µs per call on this
machine, a quarter of a whole simple query, because every call wakes the
alarm scheduler thread.  Requests here run under a deadline that one
watchdog thread checks every 10 ms instead: a request only records its
deadline, and the watchdog signals the engine whose request overran.  The
signal carries the request's number, so a late signal never hits the next
request.  Limits are thus enforced to within about 10 ms.
*/

:- meta_predicate call_with_deadline(+, 0).

:- dynamic deadline/3.                % Thread, RequestId, Deadline

%! call_with_deadline(+Seconds, :Goal) is semidet.
%
%  Runs Goal once; throws `time_limit_exceeded` when it runs longer than
%  Seconds of wall-clock time.

call_with_deadline(Seconds, Goal) :-
    must_be(number, Seconds),
    (   Seconds > 0 -> true ; domain_error(positive_time_limit, Seconds) ),
    ensure_watchdog,
    thread_self(Me),
    flag(kb_request_id, Id, Id + 1),
    get_time(Now),
    Deadline is Now + Seconds,
    setup_call_cleanup(
        ( nb_setval(kb_request_id, Id),
          assertz(deadline(Me, Id, Deadline)) ),
        once(Goal),
        ( retractall(deadline(Me, Id, _)),
          nb_setval(kb_request_id, none) )).

ensure_watchdog :-
    catch(thread_property(kb_watchdog, status(running)), _, fail),
    !.
ensure_watchdog :-
    with_mutex(kb_watchdog,
               (   catch(thread_property(kb_watchdog, status(running)), _, fail)
               ->  true
               ;   thread_create(watch, _, [alias(kb_watchdog)])
               )).

%! stop_watchdog is det.
%
%  Ends the watchdog thread, so that Prolog can halt cleanly.

stop_watchdog :-
    (   catch(thread_signal(kb_watchdog, throw(stop)), _, fail)
    ->  catch(thread_join(kb_watchdog, _), _, true)
    ;   true
    ).

watch :-
    catch(watch_loop, stop, true).

watch_loop :-
    repeat,
    sleep(0.01),
    get_time(Now),
    forall(( deadline(Thread, Id, Deadline), Now > Deadline ),
           catch(thread_signal(Thread, kb_limits:expire(Id)), _, true)),
    fail.

%  Runs in the signalled engine.

expire(Id) :-
    (   nb_current(kb_request_id, Id)
    ->  throw(time_limit_exceeded)
    ;   true
    ).
