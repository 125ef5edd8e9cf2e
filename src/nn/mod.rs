//! One-hidden-layer perceptrons: the parameter layout shared by every engine, the network's
//! forward pass, normalisation, initialisation and the saved model format.

pub mod activation;
pub mod envelope;
pub mod init;
pub mod layout;
pub mod mlp;
pub mod model;
pub mod norm;

pub use envelope::{Envelope, EnvelopeError};
pub use init::Init;
pub use layout::{Arch, Layout, LayoutError};
pub use mlp::{Mlp, MlpError};
pub use model::{Channel, Model, ModelError, TrainingInfo};
pub use norm::{MinMax, NormError, Normalization};
