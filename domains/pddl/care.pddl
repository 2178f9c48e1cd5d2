; CARE action headers (thesis Snippets 1, 3, 6, 7, corrected per docs/thesis-corrections.md).
; Types mirror the ontology classes marked care:pddlType, predicates the properties marked
; care:pddlPredicate (tests/test_domain.py keeps them in sync). `pour-frame-reachable` and
; `handle-reachable` are geometric: never stored in the KB, evaluated lazily by a registered
; function during intention inference, assumed true (optimistically) when planning.
(define (domain care)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    manipulator graspable surface content - object
    portable articulated - graspable
    container wipingtool - portable
    bottle cup bowl - container
    cerealbowl - bowl
    wiper sponge - wipingtool
    support window - surface
    table desk shelf tray nightstand - support
    drawer door - articulated
    water juice coffee milk cereal - content)

  (:predicates
    (on ?o - portable ?s - support)
    (bound ?o - graspable ?m - manipulator)
    (free ?m - manipulator)
    (filled ?c - container ?l - content)
    (empty ?c - container)
    (accepts ?c - container ?l - content)
    (opened ?b - bottle)
    (open ?a - articulated)
    (clean ?s - surface)
    (pour-frame-reachable ?src - bottle ?goal - container)
    (handle-reachable ?a - articulated))

  ; Snippet 3.
  (:action pick
    :parameters (?o - portable ?s - support ?m - manipulator)
    :precondition (and (free ?m) (on ?o ?s))
    :effect (and (bound ?o ?m) (not (free ?m)) (not (on ?o ?s))))

  ; Snippet 1.
  (:action place
    :parameters (?o - portable ?s - support ?m - manipulator)
    :precondition (bound ?o ?m)
    :effect (and (on ?o ?s) (not (bound ?o ?m)) (free ?m)))

  ; Snippet 6 as the text means it: source open and filled, target empty and accepting the
  ; content, a pouring frame of the target reachable.
  (:action pour
    :parameters (?src - bottle ?goal - container ?l - content ?m - manipulator)
    :precondition (and (bound ?src ?m) (opened ?src) (filled ?src ?l)
                       (empty ?goal) (accepts ?goal ?l) (pour-frame-reachable ?src ?goal))
    :effect (and (filled ?goal ?l) (not (empty ?goal))
                 (not (filled ?src ?l)) (empty ?src)))

  (:action wipe
    :parameters (?t - wipingtool ?s - surface ?m - manipulator)
    :precondition (bound ?t ?m)
    :effect (clean ?s))

  ; Binding the hand to a handle (the pick activity's first phases on a drawer or door).
  (:action grasp
    :parameters (?a - articulated ?m - manipulator)
    :precondition (free ?m)
    :effect (and (bound ?a ?m) (not (free ?m))))

  ; Snippet 7 with one drawer parameter; the release is part of the action.
  (:action open-drawer
    :parameters (?d - drawer ?m - manipulator)
    :precondition (and (bound ?d ?m) (not (open ?d)))
    :effect (and (open ?d) (not (bound ?d ?m)) (free ?m)))

  (:action close-drawer
    :parameters (?d - drawer ?m - manipulator)
    :precondition (and (bound ?d ?m) (open ?d))
    :effect (and (not (open ?d)) (not (bound ?d ?m)) (free ?m)))

  (:action open-door
    :parameters (?d - door ?m - manipulator)
    :precondition (and (bound ?d ?m) (not (open ?d)) (handle-reachable ?d))
    :effect (and (open ?d) (not (bound ?d ?m)) (free ?m))))
