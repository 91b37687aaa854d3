MSG: action_msgs/msg/GoalInfo
unique_identifier_msgs/msg/UUID goal_id
builtin_interfaces/msg/Time stamp
================================================================================
MSG: action_msgs/msg/GoalStatus
int8 STATUS_UNKNOWN=0
int8 STATUS_ACCEPTED=1
int8 STATUS_EXECUTING=2
int8 STATUS_CANCELING=3
int8 STATUS_SUCCEEDED=4
int8 STATUS_CANCELED=5
int8 STATUS_ABORTED=6
action_msgs/msg/GoalInfo goal_info
int8 status
================================================================================
MSG: action_msgs/msg/GoalStatusArray
action_msgs/msg/GoalStatus[] status_list
================================================================================
MSG: builtin_interfaces/msg/Duration
int32 sec
uint32 nanosec
================================================================================
MSG: builtin_interfaces/msg/Time
int32 sec
uint32 nanosec
================================================================================
MSG: diagnostic_msgs/msg/DiagnosticArray
std_msgs/msg/Header header
diagnostic_msgs/msg/DiagnosticStatus[] status
================================================================================
MSG: diagnostic_msgs/msg/DiagnosticStatus
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3
byte level
string name
string message
string hardware_id
diagnostic_msgs/msg/KeyValue[] values
================================================================================
MSG: diagnostic_msgs/msg/KeyValue
string key
string value
================================================================================
MSG: geometry_msgs/msg/Accel
geometry_msgs/msg/Vector3 linear
geometry_msgs/msg/Vector3 angular
================================================================================
MSG: geometry_msgs/msg/AccelStamped
std_msgs/msg/Header header
geometry_msgs/msg/Accel accel
================================================================================
MSG: geometry_msgs/msg/AccelWithCovariance
geometry_msgs/msg/Accel accel
float64[36] covariance
================================================================================
MSG: geometry_msgs/msg/AccelWithCovarianceStamped
std_msgs/msg/Header header
geometry_msgs/msg/AccelWithCovariance accel
================================================================================
MSG: geometry_msgs/msg/Inertia
float64 m
geometry_msgs/msg/Vector3 com
float64 ixx
float64 ixy
float64 ixz
float64 iyy
float64 iyz
float64 izz
================================================================================
MSG: geometry_msgs/msg/InertiaStamped
std_msgs/msg/Header header
geometry_msgs/msg/Inertia inertia
================================================================================
MSG: geometry_msgs/msg/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/msg/Point32
float32 x
float32 y
float32 z
================================================================================
MSG: geometry_msgs/msg/PointStamped
std_msgs/msg/Header header
geometry_msgs/msg/Point point
================================================================================
MSG: geometry_msgs/msg/Polygon
geometry_msgs/msg/Point32[] points
================================================================================
MSG: geometry_msgs/msg/PolygonInstance
geometry_msgs/msg/Polygon polygon
int64 id
================================================================================
MSG: geometry_msgs/msg/PolygonInstanceStamped
std_msgs/msg/Header header
geometry_msgs/msg/PolygonInstance polygon
================================================================================
MSG: geometry_msgs/msg/PolygonStamped
std_msgs/msg/Header header
geometry_msgs/msg/Polygon polygon
================================================================================
MSG: geometry_msgs/msg/Pose
geometry_msgs/msg/Point position
geometry_msgs/msg/Quaternion orientation
================================================================================
MSG: geometry_msgs/msg/Pose2D
float64 x
float64 y
float64 theta
================================================================================
MSG: geometry_msgs/msg/PoseArray
std_msgs/msg/Header header
geometry_msgs/msg/Pose[] poses
================================================================================
MSG: geometry_msgs/msg/PoseStamped
std_msgs/msg/Header header
geometry_msgs/msg/Pose pose
================================================================================
MSG: geometry_msgs/msg/PoseWithCovariance
geometry_msgs/msg/Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/msg/PoseWithCovarianceStamped
std_msgs/msg/Header header
geometry_msgs/msg/PoseWithCovariance pose
================================================================================
MSG: geometry_msgs/msg/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/msg/QuaternionStamped
std_msgs/msg/Header header
geometry_msgs/msg/Quaternion quaternion
================================================================================
MSG: geometry_msgs/msg/Transform
geometry_msgs/msg/Vector3 translation
geometry_msgs/msg/Quaternion rotation
================================================================================
MSG: geometry_msgs/msg/TransformStamped
std_msgs/msg/Header header
string child_frame_id
geometry_msgs/msg/Transform transform
================================================================================
MSG: geometry_msgs/msg/Twist
geometry_msgs/msg/Vector3 linear
geometry_msgs/msg/Vector3 angular
================================================================================
MSG: geometry_msgs/msg/TwistStamped
std_msgs/msg/Header header
geometry_msgs/msg/Twist twist
================================================================================
MSG: geometry_msgs/msg/TwistWithCovariance
geometry_msgs/msg/Twist twist
float64[36] covariance
================================================================================
MSG: geometry_msgs/msg/TwistWithCovarianceStamped
std_msgs/msg/Header header
geometry_msgs/msg/TwistWithCovariance twist
================================================================================
MSG: geometry_msgs/msg/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/msg/Vector3Stamped
std_msgs/msg/Header header
geometry_msgs/msg/Vector3 vector
================================================================================
MSG: geometry_msgs/msg/VelocityStamped
std_msgs/msg/Header header
string body_frame_id
string reference_frame_id
geometry_msgs/msg/Twist velocity
================================================================================
MSG: geometry_msgs/msg/Wrench
geometry_msgs/msg/Vector3 force
geometry_msgs/msg/Vector3 torque
================================================================================
MSG: geometry_msgs/msg/WrenchStamped
std_msgs/msg/Header header
geometry_msgs/msg/Wrench wrench
================================================================================
MSG: lifecycle_msgs/msg/State
uint8 PRIMARY_STATE_UNKNOWN=0
uint8 PRIMARY_STATE_UNCONFIGURED=1
uint8 PRIMARY_STATE_INACTIVE=2
uint8 PRIMARY_STATE_ACTIVE=3
uint8 PRIMARY_STATE_FINALIZED=4
uint8 TRANSITION_STATE_CONFIGURING=10
uint8 TRANSITION_STATE_CLEANINGUP=11
uint8 TRANSITION_STATE_SHUTTINGDOWN=12
uint8 TRANSITION_STATE_ACTIVATING=13
uint8 TRANSITION_STATE_DEACTIVATING=14
uint8 TRANSITION_STATE_ERRORPROCESSING=15
uint8 id
string label
================================================================================
MSG: lifecycle_msgs/msg/Transition
uint8 TRANSITION_CREATE=0
uint8 TRANSITION_CONFIGURE=1
uint8 TRANSITION_CLEANUP=2
uint8 TRANSITION_ACTIVATE=3
uint8 TRANSITION_DEACTIVATE=4
uint8 TRANSITION_UNCONFIGURED_SHUTDOWN=5
uint8 TRANSITION_INACTIVE_SHUTDOWN=6
uint8 TRANSITION_ACTIVE_SHUTDOWN=7
uint8 TRANSITION_DESTROY=8
uint8 TRANSITION_ON_CONFIGURE_SUCCESS=10
uint8 TRANSITION_ON_CONFIGURE_FAILURE=11
uint8 TRANSITION_ON_CONFIGURE_ERROR=12
uint8 TRANSITION_ON_CLEANUP_SUCCESS=20
uint8 TRANSITION_ON_CLEANUP_FAILURE=21
uint8 TRANSITION_ON_CLEANUP_ERROR=22
uint8 TRANSITION_ON_ACTIVATE_SUCCESS=30
uint8 TRANSITION_ON_ACTIVATE_FAILURE=31
uint8 TRANSITION_ON_ACTIVATE_ERROR=32
uint8 TRANSITION_ON_DEACTIVATE_SUCCESS=40
uint8 TRANSITION_ON_DEACTIVATE_FAILURE=41
uint8 TRANSITION_ON_DEACTIVATE_ERROR=42
uint8 TRANSITION_ON_SHUTDOWN_SUCCESS=50
uint8 TRANSITION_ON_SHUTDOWN_FAILURE=51
uint8 TRANSITION_ON_SHUTDOWN_ERROR=52
uint8 TRANSITION_ON_ERROR_SUCCESS=60
uint8 TRANSITION_ON_ERROR_FAILURE=61
uint8 TRANSITION_ON_ERROR_ERROR=62
uint8 TRANSITION_CALLBACK_SUCCESS=97
uint8 TRANSITION_CALLBACK_FAILURE=98
uint8 TRANSITION_CALLBACK_ERROR=99
uint8 id
string label
================================================================================
MSG: lifecycle_msgs/msg/TransitionDescription
lifecycle_msgs/msg/Transition transition
lifecycle_msgs/msg/State start_state
lifecycle_msgs/msg/State goal_state
================================================================================
MSG: lifecycle_msgs/msg/TransitionEvent
uint64 timestamp
lifecycle_msgs/msg/Transition transition
lifecycle_msgs/msg/State start_state
lifecycle_msgs/msg/State goal_state
================================================================================
MSG: nav_msgs/msg/GridCells
std_msgs/msg/Header header
float32 cell_width
float32 cell_height
geometry_msgs/msg/Point[] cells
================================================================================
MSG: nav_msgs/msg/MapMetaData
builtin_interfaces/msg/Time map_load_time
float32 resolution
uint32 width
uint32 height
geometry_msgs/msg/Pose origin
================================================================================
MSG: nav_msgs/msg/OccupancyGrid
std_msgs/msg/Header header
nav_msgs/msg/MapMetaData info
int8[] data
================================================================================
MSG: nav_msgs/msg/Odometry
std_msgs/msg/Header header
string child_frame_id
geometry_msgs/msg/PoseWithCovariance pose
geometry_msgs/msg/TwistWithCovariance twist
================================================================================
MSG: nav_msgs/msg/Path
std_msgs/msg/Header header
geometry_msgs/msg/PoseStamped[] poses
================================================================================
MSG: rcl_interfaces/msg/FloatingPointRange
float64 from_value
float64 to_value
float64 step
================================================================================
MSG: rcl_interfaces/msg/IntegerRange
int64 from_value
int64 to_value
uint64 step
================================================================================
MSG: rcl_interfaces/msg/ListParametersResult
string[] names
string[] prefixes
================================================================================
MSG: rcl_interfaces/msg/Log
uint8 DEBUG=10
uint8 INFO=20
uint8 WARN=30
uint8 ERROR=40
uint8 FATAL=50
builtin_interfaces/msg/Time stamp
uint8 level
string name
string msg
string file
string function
uint32 line
================================================================================
MSG: rcl_interfaces/msg/LoggerLevel
uint8 LOG_LEVEL_UNKNOWN=0
uint8 LOG_LEVEL_DEBUG=10
uint8 LOG_LEVEL_INFO=20
uint8 LOG_LEVEL_WARN=30
uint8 LOG_LEVEL_ERROR=40
uint8 LOG_LEVEL_FATAL=50
string name
uint32 level
================================================================================
MSG: rcl_interfaces/msg/Parameter
string name
rcl_interfaces/msg/ParameterValue value
================================================================================
MSG: rcl_interfaces/msg/ParameterDescriptor
string name
uint8 type
string description
string additional_constraints
bool read_only
bool dynamic_typing
rcl_interfaces/msg/FloatingPointRange[<=1] floating_point_range
rcl_interfaces/msg/IntegerRange[<=1] integer_range
================================================================================
MSG: rcl_interfaces/msg/ParameterEvent
builtin_interfaces/msg/Time stamp
string node
rcl_interfaces/msg/Parameter[] new_parameters
rcl_interfaces/msg/Parameter[] changed_parameters
rcl_interfaces/msg/Parameter[] deleted_parameters
================================================================================
MSG: rcl_interfaces/msg/ParameterEventDescriptors
rcl_interfaces/msg/ParameterDescriptor[] new_parameters
rcl_interfaces/msg/ParameterDescriptor[] changed_parameters
rcl_interfaces/msg/ParameterDescriptor[] deleted_parameters
================================================================================
MSG: rcl_interfaces/msg/ParameterType
uint8 PARAMETER_NOT_SET=0
uint8 PARAMETER_BOOL=1
uint8 PARAMETER_INTEGER=2
uint8 PARAMETER_DOUBLE=3
uint8 PARAMETER_STRING=4
uint8 PARAMETER_BYTE_ARRAY=5
uint8 PARAMETER_BOOL_ARRAY=6
uint8 PARAMETER_INTEGER_ARRAY=7
uint8 PARAMETER_DOUBLE_ARRAY=8
uint8 PARAMETER_STRING_ARRAY=9
================================================================================
MSG: rcl_interfaces/msg/ParameterValue
uint8 type
bool bool_value
int64 integer_value
float64 double_value
string string_value
byte[] byte_array_value
bool[] bool_array_value
int64[] integer_array_value
float64[] double_array_value
string[] string_array_value
================================================================================
MSG: rcl_interfaces/msg/SetLoggerLevelsResult
bool successful
string reason
================================================================================
MSG: rcl_interfaces/msg/SetParametersResult
bool successful
string reason
================================================================================
MSG: rosbag2_interfaces/msg/ReadSplitEvent
string closed_file
string opened_file
string node_name
================================================================================
MSG: rosbag2_interfaces/msg/WriteSplitEvent
string closed_file
string opened_file
string node_name
================================================================================
MSG: rosgraph_msgs/msg/Clock
builtin_interfaces/msg/Time clock
================================================================================
MSG: sensor_msgs/msg/BatteryState
uint8 POWER_SUPPLY_STATUS_UNKNOWN=0
uint8 POWER_SUPPLY_STATUS_CHARGING=1
uint8 POWER_SUPPLY_STATUS_DISCHARGING=2
uint8 POWER_SUPPLY_STATUS_NOT_CHARGING=3
uint8 POWER_SUPPLY_STATUS_FULL=4
uint8 POWER_SUPPLY_HEALTH_UNKNOWN=0
uint8 POWER_SUPPLY_HEALTH_GOOD=1
uint8 POWER_SUPPLY_HEALTH_OVERHEAT=2
uint8 POWER_SUPPLY_HEALTH_DEAD=3
uint8 POWER_SUPPLY_HEALTH_OVERVOLTAGE=4
uint8 POWER_SUPPLY_HEALTH_UNSPEC_FAILURE=5
uint8 POWER_SUPPLY_HEALTH_COLD=6
uint8 POWER_SUPPLY_HEALTH_WATCHDOG_TIMER_EXPIRE=7
uint8 POWER_SUPPLY_HEALTH_SAFETY_TIMER_EXPIRE=8
uint8 POWER_SUPPLY_TECHNOLOGY_UNKNOWN=0
uint8 POWER_SUPPLY_TECHNOLOGY_NIMH=1
uint8 POWER_SUPPLY_TECHNOLOGY_LION=2
uint8 POWER_SUPPLY_TECHNOLOGY_LIPO=3
uint8 POWER_SUPPLY_TECHNOLOGY_LIFE=4
uint8 POWER_SUPPLY_TECHNOLOGY_NICD=5
uint8 POWER_SUPPLY_TECHNOLOGY_LIMN=6
uint8 POWER_SUPPLY_TECHNOLOGY_TERNARY=7
uint8 POWER_SUPPLY_TECHNOLOGY_VRLA=8
std_msgs/msg/Header header
float32 voltage
float32 temperature
float32 current
float32 charge
float32 capacity
float32 design_capacity
float32 percentage
uint8 power_supply_status
uint8 power_supply_health
uint8 power_supply_technology
bool present
float32[] cell_voltage
float32[] cell_temperature
string location
string serial_number
================================================================================
MSG: sensor_msgs/msg/CameraInfo
std_msgs/msg/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
sensor_msgs/msg/RegionOfInterest roi
================================================================================
MSG: sensor_msgs/msg/ChannelFloat32
string name
float32[] values
================================================================================
MSG: sensor_msgs/msg/CompressedImage
std_msgs/msg/Header header
string format
uint8[] data
================================================================================
MSG: sensor_msgs/msg/FluidPressure
std_msgs/msg/Header header
float64 fluid_pressure
float64 variance
================================================================================
MSG: sensor_msgs/msg/Illuminance
std_msgs/msg/Header header
float64 illuminance
float64 variance
================================================================================
MSG: sensor_msgs/msg/Image
std_msgs/msg/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: sensor_msgs/msg/Imu
std_msgs/msg/Header header
geometry_msgs/msg/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/msg/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/msg/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: sensor_msgs/msg/JointState
std_msgs/msg/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: sensor_msgs/msg/Joy
std_msgs/msg/Header header
float32[] axes
int32[] buttons
================================================================================
MSG: sensor_msgs/msg/JoyFeedback
uint8 TYPE_LED=0
uint8 TYPE_RUMBLE=1
uint8 TYPE_BUZZER=2
uint8 type
uint8 id
float32 intensity
================================================================================
MSG: sensor_msgs/msg/JoyFeedbackArray
sensor_msgs/msg/JoyFeedback[] array
================================================================================
MSG: sensor_msgs/msg/LaserEcho
float32[] echoes
================================================================================
MSG: sensor_msgs/msg/LaserScan
std_msgs/msg/Header header
float32 angle_min
float32 angle_max
float32 angle_increment
float32 time_increment
float32 scan_time
float32 range_min
float32 range_max
float32[] ranges
float32[] intensities
================================================================================
MSG: sensor_msgs/msg/MagneticField
std_msgs/msg/Header header
geometry_msgs/msg/Vector3 magnetic_field
float64[9] magnetic_field_covariance
================================================================================
MSG: sensor_msgs/msg/MultiDOFJointState
std_msgs/msg/Header header
string[] joint_names
geometry_msgs/msg/Transform[] transforms
geometry_msgs/msg/Twist[] twist
geometry_msgs/msg/Wrench[] wrench
================================================================================
MSG: sensor_msgs/msg/MultiEchoLaserScan
std_msgs/msg/Header header
float32 angle_min
float32 angle_max
float32 angle_increment
float32 time_increment
float32 scan_time
float32 range_min
float32 range_max
sensor_msgs/msg/LaserEcho[] ranges
sensor_msgs/msg/LaserEcho[] intensities
================================================================================
MSG: sensor_msgs/msg/NavSatFix
uint8 COVARIANCE_TYPE_UNKNOWN=0
uint8 COVARIANCE_TYPE_APPROXIMATED=1
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2
uint8 COVARIANCE_TYPE_KNOWN=3
std_msgs/msg/Header header
sensor_msgs/msg/NavSatStatus status
float64 latitude
float64 longitude
float64 altitude
float64[9] position_covariance
uint8 position_covariance_type
================================================================================
MSG: sensor_msgs/msg/NavSatStatus
int8 STATUS_UNKNOWN=-2
int8 STATUS_NO_FIX=-1
int8 STATUS_FIX=0
int8 STATUS_SBAS_FIX=1
int8 STATUS_GBAS_FIX=2
uint16 SERVICE_UNKNOWN=0
uint16 SERVICE_GPS=1
uint16 SERVICE_GLONASS=2
uint16 SERVICE_COMPASS=4
uint16 SERVICE_GALILEO=8
int8 status
uint16 service
================================================================================
MSG: sensor_msgs/msg/PointCloud
std_msgs/msg/Header header
geometry_msgs/msg/Point32[] points
sensor_msgs/msg/ChannelFloat32[] channels
================================================================================
MSG: sensor_msgs/msg/PointCloud2
std_msgs/msg/Header header
uint32 height
uint32 width
sensor_msgs/msg/PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
================================================================================
MSG: sensor_msgs/msg/PointField
uint8 INT8=1
uint8 UINT8=2
uint8 INT16=3
uint8 UINT16=4
uint8 INT32=5
uint8 UINT32=6
uint8 FLOAT32=7
uint8 FLOAT64=8
string name
uint32 offset
uint8 datatype
uint32 count
================================================================================
MSG: sensor_msgs/msg/Range
uint8 ULTRASOUND=0
uint8 INFRARED=1
std_msgs/msg/Header header
uint8 radiation_type
float32 field_of_view
float32 min_range
float32 max_range
float32 range
float32 variance
================================================================================
MSG: sensor_msgs/msg/RegionOfInterest
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
================================================================================
MSG: sensor_msgs/msg/RelativeHumidity
std_msgs/msg/Header header
float64 relative_humidity
float64 variance
================================================================================
MSG: sensor_msgs/msg/Temperature
std_msgs/msg/Header header
float64 temperature
float64 variance
================================================================================
MSG: sensor_msgs/msg/TimeReference
std_msgs/msg/Header header
builtin_interfaces/msg/Time time_ref
string source
================================================================================
MSG: service_msgs/msg/ServiceEventInfo
uint8 REQUEST_SENT=0
uint8 REQUEST_RECEIVED=1
uint8 RESPONSE_SENT=2
uint8 RESPONSE_RECEIVED=3
uint8 event_type
builtin_interfaces/msg/Time stamp
char[16] client_gid
int64 sequence_number
================================================================================
MSG: shape_msgs/msg/Mesh
shape_msgs/msg/MeshTriangle[] triangles
geometry_msgs/msg/Point[] vertices
================================================================================
MSG: shape_msgs/msg/MeshTriangle
uint32[3] vertex_indices
================================================================================
MSG: shape_msgs/msg/Plane
float64[4] coef
================================================================================
MSG: shape_msgs/msg/SolidPrimitive
uint8 BOX=1
uint8 SPHERE=2
uint8 CYLINDER=3
uint8 CONE=4
uint8 PRISM=5
uint8 BOX_X=0
uint8 BOX_Y=1
uint8 BOX_Z=2
uint8 SPHERE_RADIUS=0
uint8 CYLINDER_HEIGHT=0
uint8 CYLINDER_RADIUS=1
uint8 CONE_HEIGHT=0
uint8 CONE_RADIUS=1
uint8 PRISM_HEIGHT=0
uint8 type
float64[<=3] dimensions
geometry_msgs/msg/Polygon polygon
================================================================================
MSG: statistics_msgs/msg/MetricsMessage
string measurement_source_name
string metrics_source
string unit
builtin_interfaces/msg/Time window_start
builtin_interfaces/msg/Time window_stop
statistics_msgs/msg/StatisticDataPoint[] statistics
================================================================================
MSG: statistics_msgs/msg/StatisticDataPoint
uint8 data_type
float64 data
================================================================================
MSG: statistics_msgs/msg/StatisticDataType
uint8 STATISTICS_DATA_TYPE_UNINITIALIZED=0
uint8 STATISTICS_DATA_TYPE_AVERAGE=1
uint8 STATISTICS_DATA_TYPE_MINIMUM=2
uint8 STATISTICS_DATA_TYPE_MAXIMUM=3
uint8 STATISTICS_DATA_TYPE_STDDEV=4
uint8 STATISTICS_DATA_TYPE_SAMPLE_COUNT=5
================================================================================
MSG: std_msgs/msg/Bool
bool data
================================================================================
MSG: std_msgs/msg/Byte
byte data
================================================================================
MSG: std_msgs/msg/ByteMultiArray
std_msgs/msg/MultiArrayLayout layout
byte[] data
================================================================================
MSG: std_msgs/msg/Char
char data
================================================================================
MSG: std_msgs/msg/ColorRGBA
float32 r
float32 g
float32 b
float32 a
================================================================================
MSG: std_msgs/msg/Empty
================================================================================
MSG: std_msgs/msg/Float32
float32 data
================================================================================
MSG: std_msgs/msg/Float32MultiArray
std_msgs/msg/MultiArrayLayout layout
float32[] data
================================================================================
MSG: std_msgs/msg/Float64
float64 data
================================================================================
MSG: std_msgs/msg/Float64MultiArray
std_msgs/msg/MultiArrayLayout layout
float64[] data
================================================================================
MSG: std_msgs/msg/Header
builtin_interfaces/msg/Time stamp
string frame_id
================================================================================
MSG: std_msgs/msg/Int16
int16 data
================================================================================
MSG: std_msgs/msg/Int16MultiArray
std_msgs/msg/MultiArrayLayout layout
int16[] data
================================================================================
MSG: std_msgs/msg/Int32
int32 data
================================================================================
MSG: std_msgs/msg/Int32MultiArray
std_msgs/msg/MultiArrayLayout layout
int32[] data
================================================================================
MSG: std_msgs/msg/Int64
int64 data
================================================================================
MSG: std_msgs/msg/Int64MultiArray
std_msgs/msg/MultiArrayLayout layout
int64[] data
================================================================================
MSG: std_msgs/msg/Int8
int8 data
================================================================================
MSG: std_msgs/msg/Int8MultiArray
std_msgs/msg/MultiArrayLayout layout
int8[] data
================================================================================
MSG: std_msgs/msg/MultiArrayDimension
string label
uint32 size
uint32 stride
================================================================================
MSG: std_msgs/msg/MultiArrayLayout
std_msgs/msg/MultiArrayDimension[] dim
uint32 data_offset
================================================================================
MSG: std_msgs/msg/String
string data
================================================================================
MSG: std_msgs/msg/UInt16
uint16 data
================================================================================
MSG: std_msgs/msg/UInt16MultiArray
std_msgs/msg/MultiArrayLayout layout
uint16[] data
================================================================================
MSG: std_msgs/msg/UInt32
uint32 data
================================================================================
MSG: std_msgs/msg/UInt32MultiArray
std_msgs/msg/MultiArrayLayout layout
uint32[] data
================================================================================
MSG: std_msgs/msg/UInt64
uint64 data
================================================================================
MSG: std_msgs/msg/UInt64MultiArray
std_msgs/msg/MultiArrayLayout layout
uint64[] data
================================================================================
MSG: std_msgs/msg/UInt8
uint8 data
================================================================================
MSG: std_msgs/msg/UInt8MultiArray
std_msgs/msg/MultiArrayLayout layout
uint8[] data
================================================================================
MSG: tf2_msgs/msg/TF2Error
uint8 NO_ERROR=0
uint8 LOOKUP_ERROR=1
uint8 CONNECTIVITY_ERROR=2
uint8 EXTRAPOLATION_ERROR=3
uint8 INVALID_ARGUMENT_ERROR=4
uint8 TIMEOUT_ERROR=5
uint8 TRANSFORM_ERROR=6
uint8 error
string error_string
================================================================================
MSG: tf2_msgs/msg/TFMessage
geometry_msgs/msg/TransformStamped[] transforms
================================================================================
MSG: trajectory_msgs/msg/JointTrajectory
std_msgs/msg/Header header
string[] joint_names
trajectory_msgs/msg/JointTrajectoryPoint[] points
================================================================================
MSG: trajectory_msgs/msg/JointTrajectoryPoint
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/msg/Duration time_from_start
================================================================================
MSG: trajectory_msgs/msg/MultiDOFJointTrajectory
std_msgs/msg/Header header
string[] joint_names
trajectory_msgs/msg/MultiDOFJointTrajectoryPoint[] points
================================================================================
MSG: trajectory_msgs/msg/MultiDOFJointTrajectoryPoint
geometry_msgs/msg/Transform[] transforms
geometry_msgs/msg/Twist[] velocities
geometry_msgs/msg/Twist[] accelerations
builtin_interfaces/msg/Duration time_from_start
================================================================================
MSG: unique_identifier_msgs/msg/UUID
uint8[16] uuid
================================================================================
MSG: visualization_msgs/msg/ImageMarker
int32 CIRCLE=0
int32 LINE_STRIP=1
int32 LINE_LIST=2
int32 POLYGON=3
int32 POINTS=4
int32 ADD=0
int32 REMOVE=1
std_msgs/msg/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/msg/Point position
float32 scale
std_msgs/msg/ColorRGBA outline_color
uint8 filled
std_msgs/msg/ColorRGBA fill_color
builtin_interfaces/msg/Duration lifetime
geometry_msgs/msg/Point[] points
std_msgs/msg/ColorRGBA[] outline_colors
================================================================================
MSG: visualization_msgs/msg/InteractiveMarker
std_msgs/msg/Header header
geometry_msgs/msg/Pose pose
string name
string description
float32 scale
visualization_msgs/msg/MenuEntry[] menu_entries
visualization_msgs/msg/InteractiveMarkerControl[] controls
================================================================================
MSG: visualization_msgs/msg/InteractiveMarkerControl
uint8 INHERIT=0
uint8 FIXED=1
uint8 VIEW_FACING=2
uint8 NONE=0
uint8 MENU=1
uint8 BUTTON=2
uint8 MOVE_AXIS=3
uint8 MOVE_PLANE=4
uint8 ROTATE_AXIS=5
uint8 MOVE_ROTATE=6
uint8 MOVE_3D=7
uint8 ROTATE_3D=8
uint8 MOVE_ROTATE_3D=9
string name
geometry_msgs/msg/Quaternion orientation
uint8 orientation_mode
uint8 interaction_mode
bool always_visible
visualization_msgs/msg/Marker[] markers
bool independent_marker_orientation
string description
================================================================================
MSG: visualization_msgs/msg/InteractiveMarkerFeedback
uint8 KEEP_ALIVE=0
uint8 POSE_UPDATE=1
uint8 MENU_SELECT=2
uint8 BUTTON_CLICK=3
uint8 MOUSE_DOWN=4
uint8 MOUSE_UP=5
std_msgs/msg/Header header
string client_id
string marker_name
string control_name
uint8 event_type
geometry_msgs/msg/Pose pose
uint32 menu_entry_id
geometry_msgs/msg/Point mouse_point
bool mouse_point_valid
================================================================================
MSG: visualization_msgs/msg/InteractiveMarkerInit
string server_id
uint64 seq_num
visualization_msgs/msg/InteractiveMarker[] markers
================================================================================
MSG: visualization_msgs/msg/InteractiveMarkerPose
std_msgs/msg/Header header
geometry_msgs/msg/Pose pose
string name
================================================================================
MSG: visualization_msgs/msg/InteractiveMarkerUpdate
uint8 KEEP_ALIVE=0
uint8 UPDATE=1
string server_id
uint64 seq_num
uint8 type
visualization_msgs/msg/InteractiveMarker[] markers
visualization_msgs/msg/InteractiveMarkerPose[] poses
string[] erases
================================================================================
MSG: visualization_msgs/msg/Marker
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ARROW_STRIP=12
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/msg/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/msg/Pose pose
geometry_msgs/msg/Vector3 scale
std_msgs/msg/ColorRGBA color
builtin_interfaces/msg/Duration lifetime
bool frame_locked
geometry_msgs/msg/Point[] points
std_msgs/msg/ColorRGBA[] colors
string texture_resource
sensor_msgs/msg/CompressedImage texture
visualization_msgs/msg/UVCoordinate[] uv_coordinates
string text
string mesh_resource
visualization_msgs/msg/MeshFile mesh_file
bool mesh_use_embedded_materials
================================================================================
MSG: visualization_msgs/msg/MarkerArray
visualization_msgs/msg/Marker[] markers
================================================================================
MSG: visualization_msgs/msg/MenuEntry
uint8 FEEDBACK=0
uint8 ROSRUN=1
uint8 ROSLAUNCH=2
uint32 id
uint32 parent_id
string title
string command
uint8 command_type
================================================================================
MSG: visualization_msgs/msg/MeshFile
string filename
uint8[] data
================================================================================
MSG: visualization_msgs/msg/UVCoordinate
float32 u
float32 v
