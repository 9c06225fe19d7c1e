//! Every iceoryx2 service name and its quality of service, in one place. A process that opens
//! a topic with other settings than these fails at start-up, not later.

/// Hardware → controller: [`SensorSample`](crate::msg::SensorSample), every 1 ms.
pub const SENSOR: &str = "bilateral/hw/sensor";
/// Controller → hardware: [`MotorCommand`](crate::msg::MotorCommand), every 1 ms.
pub const COMMAND: &str = "bilateral/hw/command";
/// Lockstep, hardware → controller: the sensor sample as a blackboard entry
/// ([`ipc::handoff`](crate::ipc::handoff)), in place of [`SENSOR`].
pub const SENSOR_HANDOFF: &str = "bilateral/hw/sensor-handoff";
/// Lockstep, controller → hardware: the motor command as a blackboard entry, in place of
/// [`COMMAND`].
pub const COMMAND_HANDOFF: &str = "bilateral/hw/command-handoff";
/// Event: a sensor sample was published (wakes an event-waiting controller).
pub const SENSOR_READY: &str = "bilateral/hw/sensor-ready";
/// Event: a motor command was published (wakes an event-waiting hardware process).
pub const COMMAND_READY: &str = "bilateral/hw/command-ready";
/// Event, lockstep only: the controller notifies it every [`RECORDED_NOTIFY_CYCLES`] states
/// and after the last, so a lockstep recorder sleeps until there is a batch to write instead
/// of waking on its own clock (see `recorder::record`).
pub const RECORDED_READY: &str = "bilateral/controller/recorded-ready";
/// Controller → recorder, inference: [`BilateralState`](crate::msg::BilateralState), every 1 ms.
pub const STATE: &str = "bilateral/controller/state";
/// Inference → controller: [`ModelCommand`](crate::msg::ModelCommand), every 20 ms.
pub const MODEL_COMMAND: &str = "bilateral/inference/command";
/// Simulator → recorder: [`WorldBatch`](crate::msg::WorldBatch), the world samples of
/// [`WORLD_BATCH`](crate::msg::WORLD_BATCH) cycles at a time.
pub const WORLD: &str = "bilateral/sim/world";
/// Any process → supervisor: [`ControlEvent`](crate::msg::ControlEvent), when something happens.
pub const EVENTS: &str = "bilateral/events";

/// Supervisor → every process of a set: [`TrialStart`](crate::msg::TrialStart), once a trial.
pub const TRIAL: &str = "bilateral/set/trial";
/// Every process of a set → supervisor: [`TrialEnd`](crate::msg::TrialEnd), once a trial each.
pub const TRIAL_END: &str = "bilateral/set/trial-end";
/// Event: a trial was announced on [`TRIAL`] (wakes the processes of a set waiting for it).
pub const TRIAL_READY: &str = "bilateral/set/trial-ready";
/// Event: a process answered on [`TRIAL_END`] (wakes the supervisor waiting for the answers).
pub const TRIAL_END_READY: &str = "bilateral/set/trial-end-ready";

/// Subscriber buffer of the hardware topics: newest wins, the counter exposes any overwrite.
pub const HARDWARE_BUFFER: usize = 4;
/// Subscriber buffer of the recorded topics: 8 s of samples, so a recorder that is briefly
/// descheduled loses nothing (lockstep publishers block instead of overwriting).
pub const RECORDED_BUFFER: usize = 8192;
/// Lockstep: states between two [`RECORDED_READY`] notifications, a quarter of the recorded
/// buffer, so a recorder woken by one drains long before a Lossless publisher would wait.
pub const RECORDED_NOTIFY_CYCLES: u64 = (RECORDED_BUFFER / 4) as u64;
/// Subscriber buffer of the event topic.
pub const EVENT_BUFFER: usize = 256;
/// Most subscribers of one topic (recorder, inference, a monitor, a test probe).
pub const MAX_SUBSCRIBERS: usize = 4;
