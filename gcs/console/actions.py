"""Every operator action once: its key, its title and what it does, for bindings, help and palette.

`refusal` names the session check that says why an action cannot be done right now (see
`MissionSession.refusal`); the app answers those with a notice instead of acting.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OperatorAction:
    action: str  # the app's action_<action> method
    keys: str  # Textual key names, comma separated
    label: str  # in the footer
    title: str  # in the help screen and the command palette
    help: str
    refusal: str | None = None  # the session's refusal check, if the action can be impossible
    footer: bool = True


ACTIONS: tuple[OperatorAction, ...] = (
    OperatorAction(
        "mark",
        "m",
        "mark",
        "Mark a target",
        "Selection box on the video: arrows move, "
        "shift+arrows or +/- resize, enter confirms, escape cancels. Or drag a box "
        "with the mouse. Not once the video has ended.",
        "mark",
    ),
    OperatorAction(
        "delete",
        "d,delete",
        "delete",
        "Delete target",
        "Stop tracking the target under the table's cursor.",
        "delete",
    ),
    OperatorAction(
        "start",
        "s",
        "start",
        "Start mission",
        "Take off if needed and fly the planned tour.",
        "start",
    ),
    OperatorAction("hold", "h", "hold", "Hold mission", "Hover where the drone is.", "hold"),
    OperatorAction(
        "resume", "r", "resume", "Resume mission", "Fly the tour again after a hold.", "resume"
    ),
    OperatorAction(
        "home", "b", "home", "Return home", "End the mission early: fly home and land.", "return"
    ),
    OperatorAction(
        "replan",
        "p",
        "replan",
        "Re-plan now",
        "Plan the tour again from the current predictions.",
        "replan",
    ),
    OperatorAction(
        "connect",
        "c",
        "connect",
        "Connect vehicle",
        "Connect (again) to the vehicle link.",
        "connect",
        footer=False,
    ),
    OperatorAction(
        "take_off",
        "t",
        "take off",
        "Arm and take off",
        "Arm and climb to the mission altitude.",
        "take_off",
    ),
    OperatorAction(
        "land",
        "l",
        "land",
        "Land",
        "Land where the drone is (holds the mission).",
        "land",
        footer=False,
    ),
    OperatorAction(
        "toggle_play",
        "space",
        "play/pause",
        "Pause or play the video",
        "Pause or resume the replay (a live drone holds while paused).",
    ),
    OperatorAction(
        "step", "n", "step", "Step one frame", "Advance one frame while paused.", footer=False
    ),
    OperatorAction(
        "seek(-5)",
        "left_square_bracket",
        "-5s",
        "Seek back 5 s",
        "Jump the video back; the mission clock keeps running forward.",
        footer=False,
    ),
    OperatorAction(
        "seek(5)",
        "right_square_bracket",
        "+5s",
        "Seek forward 5 s",
        "Jump the video forward.",
        footer=False,
    ),
    OperatorAction(
        "speed(-1)",
        "less_than_sign,comma",
        "slower",
        "Slower replay",
        "Halve the replay speed (down to x0.25).",
        "speed",
        footer=False,
    ),
    OperatorAction(
        "speed(1)",
        "greater_than_sign,full_stop",
        "faster",
        "Faster replay",
        "Double the replay speed (up to x8).",
        "speed",
        footer=False,
    ),
    OperatorAction(
        "cycle_panes",
        "w",
        "panes",
        "Switch panes",
        "On a small terminal: show the map in place of the targets (under 100 columns), then the "
        "events in place of the plan (under 30 rows), then back.",
    ),
    OperatorAction("help", "question_mark,f1", "help", "Help", "Show the keys and what they do."),
    OperatorAction("quit", "q", "quit", "Quit", "Stop the mission loop and exit."),
)
