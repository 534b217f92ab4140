mod common;
mod fuzz;
mod layers;
mod least_squares;
mod refusals;
mod scaffold;
mod shared_data;
mod tdf_files;
